// An intermittent plume: the puff model of Farrell et al. (2002), "Filament-based atmospheric
// dispersion model to achieve short time-scale structure of odor plumes", on the world's grid.
//
// Puffs leave the source as a Poisson process and ride a 2-D wind field: the mean wind plus
// coloured noise at the corners of the region, carried inward by the field's own advection and
// diffusion. Each puff also wanders by a white-noise centre-line relative diffusion and grows.
// Concentration is the sum of the puffs' Gaussian kernels. Walls stop a puff's centre, and a
// puff adds nothing to a cell it cannot see in a straight line.
#pragma once

#include <cstdint>
#include <vector>

#include "plume/config.hpp"
#include "plume/export.hpp"
#include "plume/grid.hpp"
#include "plume/rng.hpp"

namespace plume {

// Puffs alive at once, at most: the release pauses while a region holds this many.
constexpr int kMaxPuffs = 8192;
// What keeps a step and a reset's warm-up bounded: sub-steps per step, the warm-up's sub-steps,
// and the wind field's nodes per side (EnvConfig::validate refuses more).
constexpr int kMaxPuffSubsteps = 1000;
constexpr double kMaxWarmupSubsteps = 100000.0;
constexpr double kMaxWindNodes = 256.0;

// The wind over the simulated region, on nodes at least wind_node_m apart (x east along columns,
// y south along rows, metres from the grid's top-left corner), as in Farrell et al. (2002): the
// boundary is the mean plus coloured noise at the four corners, interpolated along the edges;
// the interior follows du/dt = -(u . grad) u + K/2 laplacian(u) in explicit steps, with upwind
// differences for the advection.
class PLUME_API WindField {
 public:
  WindField() = default;
  WindField(const EnvConfig& config, double x_min, double y_min, double x_max, double y_max);

  // Mean (u, v) from the speed and the wind angle (plume_model.hpp's convention); the field
  // starts uniform at the mean with the noise at rest.
  void reset(double wind_angle);
  void advance(double dt, Rng& rng);
  // Bilinear between the nodes; the velocity at the nearest point of the region outside it.
  void velocity(double x, double y, double* u, double* v) const;

 private:
  double speed_ = 0.0, diffusivity_ = 0.0;
  double damping_ = 0.0, bandwidth_ = 0.0, gain_ = 0.0;
  double x_min_ = 0.0, y_min_ = 0.0, dx_ = 1.0, dy_ = 1.0;
  int nx_ = 0, ny_ = 0;
  double mean_u_ = 0.0, mean_v_ = 0.0;
  // Eight coloured-noise processes (u and v at four corners), each a value and its rate.
  double noise_[8] = {}, noise_rate_[8] = {};
  std::vector<double> u_, v_, next_u_, next_v_;  // ny x nx, row-major
};

// How long a plume grows before an episode starts: twice the time the mean wind takes to cross
// the grid's diagonal, so the first reading meets a developed plume anywhere downwind.
PLUME_API double puff_warmup_s(const EnvConfig& config);

class PLUME_API PuffPlume {
 public:
  PuffPlume() = default;
  explicit PuffPlume(const EnvConfig& config);

  // A new episode's plume, drawn from `seed` alone: the wind at its mean, then the plume grown
  // for warmup_s() before the first reading. `walls` must outlive the episode.
  void reset(const WallMap* walls, bool has_walls, Cell source, double wind_angle, std::uint64_t seed);
  // One world step: step_s seconds in puff_substeps sub-steps.
  void advance_step();

  // Concentration at a cell's centre now, and the direction the wind blows there (radians).
  double concentration(Cell c) const;
  double wind_angle_at(Cell c) const;
  Field concentration_field() const;
  int puffs() const { return static_cast<int>(x_.size()); }
  double time_s() const { return time_s_; }  // since the episode's first reading
  double warmup_s() const { return puff_warmup_s(config_); }

 private:
  void substep(double dt);
  bool free_at(double x, double y) const;
  Cell cell_of(double x, double y) const;

  EnvConfig config_;
  WindField wind_;
  const WallMap* walls_ = nullptr;
  bool has_walls_ = false;
  Rng rng_;
  double source_x_ = 0.0, source_y_ = 0.0;
  double x_min_ = 0.0, y_min_ = 0.0, x_max_ = 0.0, y_max_ = 0.0;
  double time_s_ = 0.0;
  double amplitude_ = 0.0;  // puff_amount / (2 pi)^(3/2)
  std::vector<double> x_, y_, r_sq_;
};

}  // namespace plume
