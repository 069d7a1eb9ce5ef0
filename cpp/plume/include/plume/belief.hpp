// The Bayesian posterior over source cells, from a robot's walls, start, measured wind and readings.
#pragma once

#include <cstdint>
#include <vector>

#include "plume/config.hpp"
#include "plume/export.hpp"
#include "plume/grid.hpp"
#include "plume/plume_model.hpp"

namespace plume {

class Env;

// One guess at how the world differs from the model: its release rate is release_scale x the
// model's a_s, the measured wind is off by wind_offset_deg (the true wind is the measured one
// minus the offset), and every reading carries `background` extra counts on average.
struct PlumeHypothesis {
  double release_scale = 1.0;
  double wind_offset_deg = 0.0;
  double background = 0.0;
};

// The posterior over source cells kept by both infotaxis variants and written into the 'belief'
// observation channel.
//
// Prior: uniform over free cells reachable from the start at Manhattan distance >=
// min_start_distance (the rules that drew the source). After a reading C at cell p, each
// candidate source s is weighted by the Poisson likelihood lambda_s(p)^C exp(-lambda_s(p)) / C!,
// where lambda_s is Eq. 4-7 with the source at s, the known walls and the measured wind; and every
// s within success_distance of p is ruled out (the search did not end there).
//
// Given several PlumeHypothesis (a prior over an unknown release rate, wind offset or sensor
// background, equally likely a priori), the posterior is over (hypothesis, source cell) pairs and
// probabilities() is its marginal over cells: the belief that does not trust the model's numbers.
// With the one default hypothesis it is the exact model's posterior above.
class PLUME_API SourceBelief {
 public:
  // Columns of expected readings kept: a search asks for its cell and the 4 around it, and the
  // next step's overlap with them, so a few steps' worth pays; a column per cell would take
  // cells^2 doubles on a large grid.
  static constexpr int kCachedColumns = 64;
  // The most memory a belief may take (its posterior, scratch and cached columns): reset refuses
  // a grid and a number of hypotheses that would need more, before allocating anything.
  static constexpr double kMaxBytes = 2.0 * 1024 * 1024 * 1024;

  void reset(Env& env);
  // The same prior from what a robot knows: its walls (kept by reference: they must outlive the
  // belief), the start cell, the measured wind direction and the config's plume and rules.
  // Throws std::invalid_argument naming a bad hypothesis (none, a scale < 0 or one taking the
  // peak reading past kMaxExpectedReading, a background < 0, a value not finite).
  void reset(const EnvConfig& config, const WallMap& walls, Cell start, double wind_angle,
             const std::vector<PlumeHypothesis>& hypotheses = {PlumeHypothesis{}});
  void observe(Cell position, int reading);
  // Expected reading at `cell` for every (hypothesis, candidate source), hypothesis-major: entry
  // h * cells + s (0 where not a candidate when the column was computed; the kCachedColumns
  // columns used last are kept until reset/set_probabilities, so a pair ruled out later keeps its
  // value: weigh by joint()). The reference is valid until the next call.
  const std::vector<double>& lambda_at(Cell cell);
  // P(source at cell), row-major, summed over the hypotheses.
  const std::vector<double>& probabilities() const { return belief_; }
  // P(hypothesis h and source at s), entry h * cells + s.
  const std::vector<double>& joint() const { return joint_; }
  int hypotheses() const { return static_cast<int>(hypotheses_.size()); }
  // P(hypothesis h) for each h, after the readings so far.
  std::vector<double> hypothesis_probabilities() const;
  double entropy_bits() const;
  // Replaces the posterior over cells (for tests), the hypotheses equally likely at every cell;
  // normalised here. Size must be H * W.
  void set_probabilities(const std::vector<double>& p);
  int width() const { return width_; }
  bool has_walls() const { return has_walls_; }
  const WallMap& walls() const { return *walls_; }
  int success_distance() const { return success_distance_; }

 private:
  void invalidate_columns();
  void update_marginal();

  PlumeParams params_{};
  std::vector<PlumeHypothesis> hypotheses_{PlumeHypothesis{}};
  std::vector<WindFrame> hypothesis_wind_;  // the true wind each hypothesis infers
  const WallMap* walls_ = nullptr;
  bool has_walls_ = false;
  int width_ = 0;
  int success_distance_ = 1;
  std::vector<double> joint_;
  std::vector<double> belief_;
  std::vector<double> updated_;  // observe()'s scratch, kept to allocate once
  // The cache: which slot holds each cell's column (-1 none), and per slot its cell, its column
  // and when it was last used (least recently used goes first).
  std::vector<int> slot_of_cell_;
  std::vector<int> cell_of_slot_;
  std::vector<std::vector<double>> columns_;
  std::vector<std::uint64_t> slot_used_;
  std::uint64_t uses_ = 0;
};

// Moves between every pair of cells of the free region a search starts in, around the known walls,
// and the posterior's expected walking distance to the source from each cell: the
// expected_distance observation channel. Cells outside the region (walls, enclosed pockets) reach
// no candidate source and read cells(), more than any walk.
class PLUME_API WalkingDistances {
 public:
  // walls: the robot's map (copied); start: a free cell of it. The moves are recomputed only for
  // a map other than the last one.
  void reset(const WallMap& walls, Cell start);
  // out[c] = sum_s P(s) moves(c, s), for the posterior p over source cells (row-major H x W,
  // zero outside the start's region, as SourceBelief's always is).
  void expected(const std::vector<double>& p, float* out) const;

 private:
  WallMap walls_;          // the map moves_ holds
  Eigen::MatrixXd moves_;  // moves_(c, s) between free cells of one region; 0 elsewhere
  std::vector<bool> in_region_;
};

}  // namespace plume
