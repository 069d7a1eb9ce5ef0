#include "plume/plume_model.hpp"

#include <cmath>

namespace plume {

double expected_reading(const PlumeParams& p, double x, double y, bool airflow, bool around_edge) {
  // r_x = 1 - a_c x^2 on 0 <= x <= a_c^(-1/2), else 0.
  const double r_x = (x >= 0.0 && x * x * p.a_c <= 1.0) ? 1.0 - p.a_c * x * x : 0.0;
  double plume = 0.0;
  if (r_x > 0.0) {
    if (airflow) {
      const double width = p.a_w + p.a_d * x;
      // width is 0 only at x = 0 with a_w = 0: a zero-width plume covers just the axis.
      const double r_y = width > 0.0 ? std::exp(-2.0 * (y / width) * (y / width)) : (y == 0.0 ? 1.0 : 0.0);
      plume = r_x * r_y;
    } else if (around_edge) {
      plume = 0.5 * r_x;
    }
  }
  const double r_m = 1.0 / (p.a_r * (x * x + y * y + 1.0));
  return p.a_s * (plume + r_m);
}

WindFrame::WindFrame(double angle, double cell_m) : cos_angle(std::cos(angle) * cell_m), sin_angle(std::sin(angle) * cell_m) {}

void WindFrame::coordinates(Cell source, Cell cell, double* x, double* y) const {
  const double east = cell.col - source.col;
  const double north = source.row - cell.row;
  *x = east * cos_angle + north * sin_angle;
  *y = north * cos_angle - east * sin_angle;
}

PlumeField::PlumeField(const PlumeParams& params, int height, int width)
    : params_(params),
      width_(width),
      lambda_(static_cast<std::size_t>(height * width), CachedLambda{0.0, 0}),
      airflow_epoch_(static_cast<std::size_t>(height * width), 0),
      airflow_(static_cast<std::size_t>(height * width), 0) {}

void PlumeField::set_episode(const WallMap* walls, bool has_walls, Cell source, double wind_angle) {
  walls_ = walls;
  has_walls_ = has_walls;
  source_ = source;
  wind_angle_ = wind_angle;
  wind_ = WindFrame(wind_angle, params_.cell_m);
  if (++epoch_ == 0) {  // wrapped after 2^32 episodes: clear the stamps once
    for (CachedLambda& entry : lambda_) entry.epoch = 0;
    std::fill(airflow_epoch_.begin(), airflow_epoch_.end(), 0);
    epoch_ = 1;
  }
}

bool PlumeField::airflow(Cell c) {
  if (!has_walls_) return true;
  const std::size_t i = index(c);
  if (airflow_epoch_[i] != epoch_) {
    airflow_epoch_[i] = epoch_;
    airflow_[i] = segment_blocked(*walls_, source_, c) ? 0 : 1;
  }
  return airflow_[i] != 0;
}

bool PlumeField::around_edge(Cell c) {
  if (!has_walls_ || airflow(c)) return false;
  for (int a = 0; a < kNumActions; ++a) {
    const Cell n = moved(c, a);
    if (is_free(*walls_, n) && airflow(n)) return true;
  }
  return false;
}

double PlumeField::at(Cell c) {
  const std::size_t i = index(c);
  if (lambda_[i].epoch == epoch_) return lambda_[i].value;
  double value = 0.0;
  if (!has_walls_ || (*walls_)(c.row, c.col) == 0) {
    double x, y;
    wind_.coordinates(source_, c, &x, &y);
    // Both wall indicators multiply r_x: skip the line-of-sight work where r_x is 0.
    const bool plume_possible = x >= 0.0 && x * x * params_.a_c <= 1.0;
    const bool flow = plume_possible && airflow(c);
    const bool edge = plume_possible && !flow && around_edge(c);
    value = expected_reading(params_, x, y, flow, edge);
  }
  lambda_[i] = {value, epoch_};
  return value;
}

Field PlumeField::field() {
  const int height = static_cast<int>(lambda_.size()) / width_;
  Field out(height, width_);
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width_; ++c) out(r, c) = at({r, c});
  return out;
}

}  // namespace plume
