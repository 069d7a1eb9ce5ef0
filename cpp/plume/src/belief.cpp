#include "plume/belief.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "plume/env.hpp"

namespace plume {
namespace {

double poisson_pmf(int k, double lambda) {
  if (lambda <= 0.0) return k == 0 ? 1.0 : 0.0;
  return std::exp(k * std::log(lambda) - lambda - std::lgamma(k + 1.0));
}

}  // namespace

void SourceBelief::reset(Env& env) { reset(env.config(), env.walls(), env.position(), env.wind_angle()); }

void SourceBelief::reset(const EnvConfig& config, const WallMap& walls, Cell start, double wind_angle) {
  params_ = PlumeParams::from(config);
  walls_ = &walls;
  has_walls_ = (walls != 0).any();
  width_ = config.width;
  success_distance_ = config.success_distance;
  wind_ = WindFrame(wind_angle);
  const auto cells = static_cast<std::size_t>(config.cells());
  belief_.assign(cells, 0.0);
  if (columns_.size() != cells) {
    columns_.assign(cells, {});  // each column allocated on first use: visited cells are few
    column_epoch_.assign(cells, 0);
    epoch_ = 0;
  }
  invalidate_columns();
  const std::vector<int> distance = bfs_distances(*walls_, start);
  double total = 0.0;
  for (std::size_t i = 0; i < cells; ++i) {
    const Cell s{static_cast<int>(i) / width_, static_cast<int>(i) % width_};
    if (distance[i] != kUnreachable && manhattan(start, s) >= config.min_start_distance) {
      belief_[i] = 1.0;
      total += 1.0;
    }
  }
  for (double& b : belief_) b /= total;
}

const std::vector<double>& SourceBelief::lambda_at(Cell cell) {
  if (walls_ == nullptr) throw std::logic_error("SourceBelief: call reset(env) first");
  if (!in_bounds(*walls_, cell))
    throw std::invalid_argument("cell (" + std::to_string(cell.row) + ", " + std::to_string(cell.col) + ") is off the grid");
  const std::size_t c = static_cast<std::size_t>(cell.row * width_ + cell.col);
  std::vector<double>& column = columns_[c];
  if (column_epoch_[c] == epoch_) return column;
  column_epoch_[c] = epoch_;
  column.resize(belief_.size());
  for (std::size_t i = 0; i < column.size(); ++i) {
    if (belief_[i] <= 0.0) {
      column[i] = 0.0;  // ruled out for good: beliefs only ever shrink to zero
      continue;
    }
    const Cell s{static_cast<int>(i) / width_, static_cast<int>(i) % width_};
    double x, y;
    wind_.coordinates(s, cell, &x, &y);
    const bool plume_possible = x >= 0.0 && x * x * params_.a_c <= 1.0;
    bool flow = true, edge = false;
    if (has_walls_ && plume_possible) {
      flow = !segment_blocked(*walls_, s, cell);
      if (!flow) {
        for (int a = 0; a < kNumActions && !edge; ++a) {
          const Cell n = moved(cell, a);
          edge = is_free(*walls_, n) && !segment_blocked(*walls_, s, n);
        }
      }
    }
    column[i] = expected_reading(params_, x, y, plume_possible && flow, plume_possible && edge);
  }
  return column;
}

void SourceBelief::observe(Cell position, int reading) {
  if (reading < 0) throw std::invalid_argument("reading must be a count >= 0, got " + std::to_string(reading));
  const std::vector<double>& lambda = lambda_at(position);
  std::vector<double>& updated = updated_;
  updated.assign(belief_.size(), 0.0);
  double total = 0.0;
  for (std::size_t i = 0; i < belief_.size(); ++i) {
    if (belief_[i] <= 0.0) continue;
    const Cell s{static_cast<int>(i) / width_, static_cast<int>(i) % width_};
    if (manhattan(s, position) <= success_distance_) continue;
    updated[i] = belief_[i] * poisson_pmf(reading, lambda[i]);
    total += updated[i];
  }
  // A reading every candidate finds impossible (underflow) carries no usable information.
  if (total <= 0.0 || !std::isfinite(total)) return;
  for (std::size_t i = 0; i < belief_.size(); ++i) belief_[i] = updated[i] / total;
}

double SourceBelief::entropy_bits() const {
  double h = 0.0;
  for (const double p : belief_)
    if (p > 0.0) h -= p * std::log2(p);
  return h;
}

void SourceBelief::set_probabilities(const std::vector<double>& p) {
  if (p.size() != belief_.size())
    throw std::invalid_argument("belief must have " + std::to_string(belief_.size()) + " entries, got " +
                                std::to_string(p.size()));
  double total = 0.0;
  for (const double v : p) {
    if (!(v >= 0.0) || !std::isfinite(v)) throw std::invalid_argument("belief entries must be finite and >= 0");
    total += v;
  }
  if (total <= 0.0) throw std::invalid_argument("belief must have a positive sum");
  for (std::size_t i = 0; i < p.size(); ++i) belief_[i] = p[i] / total;
  invalidate_columns();  // cached columns hold zeros outside the old support
}

void SourceBelief::invalidate_columns() {
  if (++epoch_ == 0) {
    std::fill(column_epoch_.begin(), column_epoch_.end(), 0);
    epoch_ = 1;
  }
}

}  // namespace plume
