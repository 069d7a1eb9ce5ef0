// Baseline searchers and the paired evaluation loop. Every policy sees the Env the way the robot
// would (its walls, wind, position and readings), except the oracle, which is told the source.
#pragma once

#include <Eigen/Core>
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

// "random", "greedy", "oracle", "infotaxis", "space_aware_infotaxis", "sweep_infotaxis" or
// "walk_infotaxis".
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

// Columns over a belief's (hypothesis, source) pairs, one per cell, computed on first use and kept
// for the `capacity` cells used last. They depend on the map and the wind: clear() at every new
// search.
class PLUME_API CellColumns {
 public:
  explicit CellColumns(int capacity) : capacity_(capacity) {}
  void clear();
  // The column of cell index `cell` (row * width + col) of a grid of `cells` cells, marked used,
  // or nullptr if it is not kept.
  const Eigen::VectorXd* find(std::size_t cells, int cell);
  // The slot for the column of `cell` (after find() returned nullptr), for the caller to fill.
  Eigen::VectorXd& add(int cell);

 private:
  int capacity_;
  std::vector<int> slot_of_cell_, cell_of_slot_;
  std::vector<Eigen::VectorXd> columns_;
  std::vector<std::uint64_t> slot_used_;
  std::uint64_t uses_ = 0;
};

// The blind phase of a search, before its first reading above 0, planned: the first move of the
// walk of kHorizon moves that least expects to wait for the first event (a reading above 0, or the
// source found). Under the belief, the chance that no event has come after the cells c_1..c_j is
// S_j = sum over (hypothesis, source) pairs of P(pair) prod_i P(reading 0 at c_i | pair), 0 where
// the source is within success_distance of a c_i; the walk minimises S_1 + ... + S_kHorizon, its
// expected wait counted to the horizon. A dynamic programme over walks keeps, at each length, the
// best walk ending in each cell, so a plan costs about 2 kHorizon^2 cells x 4 moves x the pairs.
// Space-aware infotaxis scores a move by one reading ahead, and before the plume is met every
// move's reading is almost surely 0: the plan looks kHorizon readings ahead, around the walls.
class PLUME_API BlindSweep {
 public:
  // Chosen on validation episodes of the warehouse (docs/baselines.md): 10 moves walked less
  // than 4 and than 20.
  static constexpr int kHorizon = 10;

  // Forgets the cached columns: call at every new search.
  void reset();
  // The first move of the best walk from `position` under `belief` (moves: 0 up, 1 down, 2 left,
  // 3 right); `position` must have a free neighbour.
  int first_move(SourceBelief& belief, Cell position);

 private:
  // The cells a plan reaches from one step to the next, with room.
  CellColumns silent_{4 * kHorizon * kHorizon};
};

// The blind phase planned whole, for open maps: the walk of kLength moves of least
// S_1 + ... + S_kLength (BlindSweep's S_j) plus kTrackingWeight times the expected walking
// distance from where its first event comes to the source (the tracking still to walk), by
// BlindSweep's programme with the kBeam cheapest walks kept at each length. Its legs run the
// width of the map, farther than kHorizon moves can see. The walk is followed while every
// reading is 0 (the posterior then evolves as the plan assumed) and planned again when used up.
// A robot a step off it (a learner the searcher teaches) is led back onto its next cell; farther
// off, the walk is planned again from where the robot is.
class PLUME_API BlindWalk {
 public:
  // Chosen on validation episodes of the hall (docs/baselines.md).
  static constexpr int kLength = 100;
  static constexpr int kBeam = 400;
  static constexpr double kTrackingWeight = 0.5;

  // Forgets the plan and the cached columns: call at every new search.
  void reset();
  // The next move from `position` (0 up, 1 down, 2 left, 3 right); `position` must have a free
  // neighbour.
  int next_move(SourceBelief& belief, Cell position);

 private:
  void plan(SourceBelief& belief, Cell position);

  CellColumns silent_{4 * kBeam}, tracking_{4 * kBeam};
  std::vector<Cell> route_;  // the robot's cell when planned, then the walk's cells
  std::size_t reached_ = 0;  // the last cell of route_ the robot has stood on
};

// Infotaxis, space-aware infotaxis, the sweep or the walk driven by a robot's own map, wind and
// readings: no simulator state and no random numbers. The simulator's infotaxis policies are this,
// fed from an Env. "sweep_infotaxis" moves by BlindSweep until the first reading above 0, then as
// space-aware infotaxis; "walk_infotaxis" the same, but by BlindWalk on a map without walls (where
// it walks less than the sweep; among walls the sweep walks less, docs/baselines.md).
class PLUME_API ReadingSearcher {
 public:
  // name: "infotaxis", "space_aware_infotaxis", "sweep_infotaxis" or "walk_infotaxis".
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
  enum class BlindPhase { kScored, kSweep, kWalk };  // how it moves until a reading above 0
  bool space_aware_;
  BlindPhase among_walls_, in_the_open_;          // by the name
  BlindPhase blind_phase_ = BlindPhase::kScored;  // on this search's map
  bool plume_met_ = false;                        // a reading above 0 has come: the plan hands over
  WallMap walls_;
  SourceBelief belief_;
  BlindSweep blind_sweep_;
  BlindWalk blind_walk_;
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
