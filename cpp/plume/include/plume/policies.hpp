// Baseline searchers and the paired evaluation loop. Every policy sees the Env the way the robot
// would (its walls, wind, position and readings), except the oracle, which is told the source.
#pragma once

#include "plume/export.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "plume/env.hpp"

namespace plume {

struct PolicyOptions {
  bool greedy_random_ties = false;  // the paper's greedy takes the first best move in action order
};

class PLUME_API Policy {
 public:
  virtual ~Policy() = default;
  // Called right after env.reset(); `seed` drives the policy's own randomness.
  virtual void begin_episode(Env& env, std::uint64_t seed) = 0;
  // Called once per observation (after begin_episode and after every non-final step).
  virtual int act(Env& env) = 0;
};

// "random", "greedy", "oracle", "infotaxis" or "space_aware_infotaxis".
PLUME_API std::unique_ptr<Policy> make_policy(const std::string& name, const PolicyOptions& options = {});
PLUME_API const std::vector<std::string>& policy_names();

// Seed of a policy's randomness in an episode, derived from the episode seed.
PLUME_API std::uint64_t policy_seed(std::uint64_t episode_seed);

// The posterior over source cells kept by both infotaxis variants (public for tests).
//
// Prior: uniform over free cells reachable from the start at Manhattan distance >=
// min_start_distance (the rules that drew the source). After a reading C at cell p, each
// candidate source s is weighted by the Poisson likelihood lambda_s(p)^C exp(-lambda_s(p)) / C!,
// where lambda_s is Eq. 4-7 with the source at s, the known walls and the measured wind; and every
// s within success_distance of p is ruled out (the search did not end there).
class PLUME_API SourceBelief {
 public:
  void reset(Env& env);
  void observe(Cell position, int reading);
  // Expected reading at `cell` for every candidate source (0 where not a candidate when the
  // column was computed; columns are cached until reset/set_probabilities, so a source ruled out
  // later keeps its value: weigh by probabilities()).
  const std::vector<double>& lambda_at(Cell cell);
  const std::vector<double>& probabilities() const { return belief_; }
  double entropy_bits() const;
  // Replaces the posterior (for tests); normalised here. Size must be H * W.
  void set_probabilities(const std::vector<double>& p);
  int width() const { return width_; }
  bool has_walls() const { return has_walls_; }
  const WallMap& walls() const { return *walls_; }
  int success_distance() const { return success_distance_; }

 private:
  void invalidate_columns();

  PlumeParams params_{};
  const WallMap* walls_ = nullptr;
  bool has_walls_ = false;
  int width_ = 0;
  int success_distance_ = 1;
  WindFrame wind_{0.0};
  std::vector<double> belief_;
  std::vector<std::uint32_t> column_epoch_;
  std::vector<std::vector<double>> columns_;
  std::uint32_t epoch_ = 0;
};

// One move's outcome under a belief: the search ends (probability p_found) or it goes on with a
// reading k of predictive probability p(k) and a posterior of entropy H_k bits and mean walking
// distance D_k (BFS around the walls; Manhattan without walls). Infotaxis scores a move by
// sum_k p(k) H_k (a found source has H = 0); space-aware infotaxis by
// sum_k p(k) log2(D_k + 2^(H_k - 1) - 1/2) (a found source scores 0).
struct MoveScores {
  double expected_entropy = 0.0;
  double expected_space_aware = 0.0;
  double p_found = 0.0;
};
PLUME_API MoveScores score_move(SourceBelief& belief, Cell cell);

struct EpisodeOutcome {
  double reward = 0.0;
  int steps = 0;
  bool success = false;
  bool crashed = false;  // ended by a move off the grid or into a wall
};

// Plays one episode per seed; the same seeds give the same episodes whatever the policy.
PLUME_API std::vector<EpisodeOutcome> evaluate_policy(const EnvConfig& config, Policy& policy,
                                            const std::vector<std::uint64_t>& episode_seeds);

}  // namespace plume
