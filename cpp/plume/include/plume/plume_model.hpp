// The expected gas reading lambda of the paper's Eq. 4-7, for one episode's walls, source and wind.
#pragma once

#include <cstdint>
#include <vector>

#include "plume/config.hpp"
#include "plume/export.hpp"
#include "plume/grid.hpp"

namespace plume {

struct PlumeParams {
  double a_w, a_d, a_c, a_r, a_s;
  double cell_m = 1.0;  // metres per cell: WindFrame's distances are in metres
  static PlumeParams from(const EnvConfig& c) { return {c.a_w, c.a_d, c.a_c, c.a_r, c.a_s, c.cell_m}; }
};

// Eq. 4-7 for a cell at downwind distance x and crosswind distance y (metres) from the source.
// airflow (A_b) and around_edge (A_o) are the wall indicators. r_y is evaluated only where
// r_x > 0, so the plume width a_w + a_d x is never divided by where x < 0.
PLUME_API double expected_reading(const PlumeParams& p, double x, double y, bool airflow, bool around_edge);

// Wind angle convention: radians counter-clockwise from the +column direction ("east"), with
// rows growing downward ("south"); the wind blows toward that direction.
struct PLUME_API WindFrame {
  double cos_angle, sin_angle;  // each times cell_m
  explicit WindFrame(double angle, double cell_m = 1.0);
  // Downwind (x) and crosswind (y) distances, in metres, of `cell` from `source`.
  void coordinates(Cell source, Cell cell, double* x, double* y) const;
};

// Lambda over one episode, computed lazily and cached per cell: an episode needs it only at the
// cells the robot visits, while model-based searchers and plots ask for the whole field.
class PLUME_API PlumeField {
 public:
  PlumeField(const PlumeParams& params, int height, int width);

  // New plume parameters (a randomized world's), used from the next set_episode on.
  void set_params(const PlumeParams& params) { params_ = params; }
  // Starts a new episode; `walls` must outlive the episode. Invalidates every cached value.
  void set_episode(const WallMap* walls, bool has_walls, Cell source, double wind_angle);

  double at(Cell c);
  // A_b for a cell: whether the straight line from the source centre reaches it unblocked.
  bool airflow(Cell c);
  // A_o for a cell: no direct airflow, but a free 4-neighbour has it.
  bool around_edge(Cell c);
  Field field();

  Cell source() const { return source_; }
  double wind_angle() const { return wind_angle_; }

 private:
  std::size_t index(Cell c) const { return static_cast<std::size_t>(c.row * width_ + c.col); }

  PlumeParams params_;
  int width_;
  const WallMap* walls_ = nullptr;
  bool has_walls_ = false;
  Cell source_;
  double wind_angle_ = 0.0;
  WindFrame wind_{0.0, 1.0};
  // Epoch stamps make invalidation O(1) per episode, whatever the grid size.
  std::uint32_t epoch_ = 0;
  // Value and stamp side by side: one cache line per lookup on the hot path.
  struct CachedLambda {
    double value;
    std::uint32_t epoch;
  };
  std::vector<CachedLambda> lambda_;
  std::vector<std::uint32_t> airflow_epoch_;
  std::vector<std::uint8_t> airflow_;
};

}  // namespace plume
