// The Bayesian posterior over source cells, from a robot's walls, start, measured wind and readings.
#pragma once

#include "plume/export.hpp"

#include <cstdint>
#include <vector>

#include "plume/config.hpp"
#include "plume/grid.hpp"
#include "plume/plume_model.hpp"

namespace plume {

class Env;

// The posterior over source cells kept by both infotaxis variants and written into the 'belief'
// observation channel.
//
// Prior: uniform over free cells reachable from the start at Manhattan distance >=
// min_start_distance (the rules that drew the source). After a reading C at cell p, each
// candidate source s is weighted by the Poisson likelihood lambda_s(p)^C exp(-lambda_s(p)) / C!,
// where lambda_s is Eq. 4-7 with the source at s, the known walls and the measured wind; and every
// s within success_distance of p is ruled out (the search did not end there).
class PLUME_API SourceBelief {
 public:
  void reset(Env& env);
  // The same prior from what a robot knows: its walls (kept by reference: they must outlive the
  // belief), the start cell, the measured wind direction and the config's plume and rules.
  void reset(const EnvConfig& config, const WallMap& walls, Cell start, double wind_angle);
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
  std::vector<double> updated_;  // observe()'s scratch, kept to allocate once
  std::vector<std::uint32_t> column_epoch_;
  std::vector<std::vector<double>> columns_;
  std::uint32_t epoch_ = 0;
};

}  // namespace plume
