// Baseline searchers and the paired evaluation loop. Every policy sees the Env the way the robot
// would (its walls, wind, position and readings), except the oracle, which is told the source.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "plume/belief.hpp"
#include "plume/env.hpp"
#include "plume/export.hpp"
#include "plume/rng.hpp"

namespace plume {

struct PolicyOptions {
  bool greedy_random_ties = false;  // the paper's greedy takes the first best move in action order
  // The plume model the infotaxis searchers reason with (its plume parameters and rules; the grid
  // size must be the world's); none: the world's own config, a model that is exactly right.
  std::optional<EnvConfig> model;
  // What the infotaxis searchers do not trust in that model: a prior over release rates, wind
  // offsets and sensor backgrounds that their belief marginalises over (SourceBelief); the one
  // default hypothesis: the model as it is.
  std::vector<PlumeHypothesis> hypotheses{PlumeHypothesis{}};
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

// Infotaxis or space-aware infotaxis driven by a robot's own map, wind and readings: no simulator
// state and no random numbers. The simulator's infotaxis policies are this, fed from an Env.
class PLUME_API ReadingSearcher {
 public:
  // name: "infotaxis" or "space_aware_infotaxis".
  explicit ReadingSearcher(const std::string& name);
  ReadingSearcher(const ReadingSearcher&) = delete;  // the belief points into walls_
  ReadingSearcher& operator=(const ReadingSearcher&) = delete;

  // A new search. config: the grid size, the plume parameters and the search rules
  // (min_start_distance, success_distance) of the robot's world; walls: its map, height x width,
  // 1 a wall; start: where the search begins, a free cell; wind_angle: the measured wind direction
  // in radians, counter-clockwise from +column; hypotheses: as PolicyOptions'. Throws
  // std::invalid_argument naming a bad value.
  void begin(const EnvConfig& config, const WallMap& walls, Cell start, double wind_angle,
             const std::vector<PlumeHypothesis>& hypotheses = {PlumeHypothesis{}});

  // The reading measured at `position` (the start, then the cell after each move): the next
  // move, 0 up, 1 down, 2 left, 3 right. Throws std::invalid_argument for a position off the map
  // or on a wall, or a reading that is negative, not finite or not a whole count.
  int next_move(Cell position, double reading);
  // P(source at cell), row-major H x W, after the readings so far.
  const std::vector<double>& posterior() const { return belief_.probabilities(); }
  double entropy_bits() const { return belief_.entropy_bits(); }
  int width() const { return static_cast<int>(walls_.cols()); }

 private:
  bool space_aware_;
  WallMap walls_;
  SourceBelief belief_;
};

// The paper's greedy, driven by readings a robot takes at its free neighbours: readings[a] is the
// count measured at the cell move a leads to (ignored where that cell is off the map or a wall).
// The move to the highest reading; ties go to the first move in action order, or, with
// tie_breaker, uniformly at random from its draws. Throws std::invalid_argument for a position
// off the map or on a wall, or a free neighbour's reading that is negative or not finite. The
// simulator's greedy is this, with the readings drawn from the plume.
PLUME_API int greedy_move(const WallMap& walls, Cell position, const std::array<double, kNumActions>& readings,
                          Rng* tie_breaker = nullptr);

struct EpisodeOutcome {
  double reward = 0.0;
  int steps = 0;
  bool success = false;
  bool crashed = false;  // ended by a move off the grid or into a wall
};

// Plays one episode per seed; the same seeds give the same episodes whatever the policy.
// randomization: as Env's (the infotaxis searchers then reason with `config` as given).
PLUME_API std::vector<EpisodeOutcome> evaluate_policy(const EnvConfig& config, Policy& policy,
                                                      const std::vector<std::uint64_t>& episode_seeds,
                                                      const Randomization& randomization = {});

}  // namespace plume
