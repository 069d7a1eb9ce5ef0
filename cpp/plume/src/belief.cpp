#include "plume/belief.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "plume/env.hpp"

namespace plume {
namespace {

constexpr double kRadiansPerDegree = 6.283185307179586476925286766559 / 360.0;

double poisson_pmf(int k, double lambda) {
  if (lambda <= 0.0) return k == 0 ? 1.0 : 0.0;
  return std::exp(k * std::log(lambda) - lambda - std::lgamma(k + 1.0));
}

}  // namespace

void SourceBelief::reset(Env& env) { reset(env.config(), env.walls(), env.position(), env.wind_angle()); }

void SourceBelief::reset(const EnvConfig& config, const WallMap& walls, Cell start, double wind_angle,
                         const std::vector<PlumeHypothesis>& hypotheses) {
  if (hypotheses.empty()) throw std::invalid_argument("hypotheses: give at least one");
  const double peak = config.a_s * (1.0 + 1.0 / config.a_r);
  for (std::size_t h = 0; h < hypotheses.size(); ++h) {
    const PlumeHypothesis& p = hypotheses[h];
    const std::string name = "hypotheses[" + std::to_string(h) + "].";
    if (!(std::isfinite(p.release_scale) && p.release_scale >= 0.0 &&
          p.release_scale * peak + p.background <= kMaxExpectedReading))
      throw std::invalid_argument(name + "release_scale must be >= 0 and keep the peak expected reading at most 1e6, got " +
                                  std::to_string(p.release_scale));
    if (!std::isfinite(p.wind_offset_deg))
      throw std::invalid_argument(name + "wind_offset_deg must be finite, got " + std::to_string(p.wind_offset_deg));
    if (!(std::isfinite(p.background) && p.background >= 0.0))
      throw std::invalid_argument(name + "background must be finite and >= 0, got " + std::to_string(p.background));
  }
  const double bytes =
      static_cast<double>(config.cells()) * static_cast<double>(hypotheses.size()) * sizeof(double) * (kCachedColumns + 10) +
      static_cast<double>(config.cells()) * sizeof(double);  // + joint, scratch and score_move's
  if (bytes > kMaxBytes)
    throw std::invalid_argument(
        "hypotheses: " + std::to_string(hypotheses.size()) + " of them on a " + std::to_string(config.height) + " x " +
        std::to_string(config.width) + " grid need " + std::to_string(static_cast<long long>(bytes / (1 << 20))) +
        " MiB of belief, more than its limit of " + std::to_string(static_cast<long long>(kMaxBytes / (1 << 20))) +
        " MiB: give fewer hypotheses or a smaller grid");
  params_ = PlumeParams::from(config);
  hypotheses_ = hypotheses;
  hypothesis_wind_.clear();
  for (const PlumeHypothesis& p : hypotheses_)
    hypothesis_wind_.emplace_back(wind_angle - p.wind_offset_deg * kRadiansPerDegree, config.cell_m);
  walls_ = &walls;
  has_walls_ = (walls != 0).any();
  width_ = config.width;
  success_distance_ = config.success_distance;
  const auto cells = static_cast<std::size_t>(config.cells());
  belief_.assign(cells, 0.0);
  invalidate_columns();  // before the cache's map takes this grid's size
  if (slot_of_cell_.size() != cells) slot_of_cell_.assign(cells, -1);
  const std::vector<int> distance = bfs_distances(*walls_, start);
  double total = 0.0;
  for (std::size_t i = 0; i < cells; ++i) {
    const Cell s{static_cast<int>(i) / width_, static_cast<int>(i) % width_};
    if (distance[i] != kUnreachable && manhattan(start, s) >= config.min_start_distance) {
      belief_[i] = 1.0;
      total += 1.0;
    }
  }
  const double weight = 1.0 / static_cast<double>(hypotheses_.size());
  for (double& b : belief_) b /= total;
  joint_.resize(cells * hypotheses_.size());
  for (std::size_t h = 0; h < hypotheses_.size(); ++h)
    for (std::size_t i = 0; i < cells; ++i) joint_[h * cells + i] = belief_[i] * weight;
  update_marginal();
}

const std::vector<double>& SourceBelief::lambda_at(Cell cell) {
  if (walls_ == nullptr) throw std::logic_error("SourceBelief: call reset(env) first");
  if (!in_bounds(*walls_, cell))
    throw std::invalid_argument("cell (" + std::to_string(cell.row) + ", " + std::to_string(cell.col) + ") is off the grid");
  const int c = cell.row * width_ + cell.col;
  if (const int slot = slot_of_cell_[static_cast<std::size_t>(c)]; slot >= 0) {
    slot_used_[static_cast<std::size_t>(slot)] = ++uses_;
    return columns_[static_cast<std::size_t>(slot)];
  }
  std::size_t slot = 0;
  if (columns_.size() < static_cast<std::size_t>(kCachedColumns)) {
    slot = columns_.size();
    columns_.emplace_back();
    cell_of_slot_.push_back(-1);
    slot_used_.push_back(0);
  } else {
    slot = static_cast<std::size_t>(std::min_element(slot_used_.begin(), slot_used_.end()) - slot_used_.begin());
  }
  if (cell_of_slot_[slot] >= 0) slot_of_cell_[static_cast<std::size_t>(cell_of_slot_[slot])] = -1;
  cell_of_slot_[slot] = c;
  slot_of_cell_[static_cast<std::size_t>(c)] = static_cast<int>(slot);
  slot_used_[slot] = ++uses_;
  std::vector<double>& column = columns_[slot];
  const std::size_t cells = belief_.size();
  column.resize(joint_.size());
  for (std::size_t i = 0; i < cells; ++i) {
    const Cell s{static_cast<int>(i) / width_, static_cast<int>(i) % width_};
    // Line of sight does not depend on the wind: tested once per candidate, and only if needed.
    bool sight_known = false, flow = true, edge = false;
    for (std::size_t h = 0; h < hypotheses_.size(); ++h) {
      const std::size_t k = h * cells + i;
      if (joint_[k] <= 0.0) {
        column[k] = 0.0;  // ruled out for good: beliefs only ever shrink to zero
        continue;
      }
      double x, y;
      hypothesis_wind_[h].coordinates(s, cell, &x, &y);
      const bool plume_possible = x >= 0.0 && x * x * params_.a_c <= 1.0;
      if (has_walls_ && plume_possible && !sight_known) {
        sight_known = true;
        flow = !segment_blocked(*walls_, s, cell);
        if (!flow) {
          for (int a = 0; a < kNumActions && !edge; ++a) {
            const Cell n = moved(cell, a);
            edge = is_free(*walls_, n) && !segment_blocked(*walls_, s, n);
          }
        }
      }
      const PlumeHypothesis& p = hypotheses_[h];
      column[k] =
          p.release_scale * expected_reading(params_, x, y, plume_possible && flow, plume_possible && edge) + p.background;
    }
  }
  return column;
}

void SourceBelief::observe(Cell position, int reading) {
  if (reading < 0) throw std::invalid_argument("reading must be a count >= 0, got " + std::to_string(reading));
  const std::vector<double>& lambda = lambda_at(position);
  const std::size_t cells = belief_.size();
  std::vector<double>& updated = updated_;
  updated.assign(joint_.size(), 0.0);
  double total = 0.0;
  for (std::size_t k = 0; k < joint_.size(); ++k) {
    if (joint_[k] <= 0.0) continue;
    const int i = static_cast<int>(k < cells ? k : k % cells);
    if (manhattan({i / width_, i % width_}, position) <= success_distance_) continue;
    updated[k] = joint_[k] * poisson_pmf(reading, lambda[k]);
    total += updated[k];
  }
  // A reading every candidate finds impossible (underflow) carries no usable information.
  if (total <= 0.0 || !std::isfinite(total)) return;
  for (std::size_t k = 0; k < joint_.size(); ++k) joint_[k] = updated[k] / total;
  update_marginal();
}

void SourceBelief::update_marginal() {
  const std::size_t cells = belief_.size();
  std::copy(joint_.begin(), joint_.begin() + static_cast<std::ptrdiff_t>(cells), belief_.begin());
  for (std::size_t k = cells; k < joint_.size(); ++k) belief_[k % cells] += joint_[k];
}

std::vector<double> SourceBelief::hypothesis_probabilities() const {
  const std::size_t cells = belief_.size();
  std::vector<double> out(hypotheses_.size(), 0.0);
  for (std::size_t k = 0; k < joint_.size(); ++k) out[k / cells] += joint_[k];
  return out;
}

double SourceBelief::entropy_bits() const {
  double h = 0.0;
  for (const double p : belief_)
    if (p > 0.0) h -= p * std::log2(p);
  // A point mass summed over hypotheses can round to just above 1, and its entropy to just below 0.
  return std::max(0.0, h);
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
  const double weight = 1.0 / static_cast<double>(hypotheses_.size());
  for (std::size_t h = 0; h < hypotheses_.size(); ++h)
    for (std::size_t i = 0; i < p.size(); ++i) joint_[h * p.size() + i] = p[i] / total * weight;
  update_marginal();
  invalidate_columns();  // cached columns hold zeros outside the old support
}

void SourceBelief::invalidate_columns() {
  for (int& cell : cell_of_slot_) {
    if (cell >= 0) slot_of_cell_[static_cast<std::size_t>(cell)] = -1;
    cell = -1;
  }
  std::fill(slot_used_.begin(), slot_used_.end(), 0);
}

void WalkingDistances::reset(const WallMap& walls, Cell start) {
  const int cells = static_cast<int>(walls.size());
  const std::vector<int> from_start = bfs_distances(walls, start);
  in_region_.assign(static_cast<std::size_t>(cells), false);
  for (int c = 0; c < cells; ++c)
    in_region_[static_cast<std::size_t>(c)] = from_start[static_cast<std::size_t>(c)] != kUnreachable;
  // The moves depend on the map alone (0 between cells of different regions): a map met again,
  // every episode of a configuration without random walls, keeps them.
  if (walls_.rows() == walls.rows() && walls_.cols() == walls.cols() && (walls_ == walls).all()) return;
  walls_ = walls;
  moves_.setZero(cells, cells);
  const int width = static_cast<int>(walls.cols());
  for (int s = 0; s < cells; ++s) {
    if (walls.data()[s]) continue;
    const std::vector<int> from_s = bfs_distances(walls, Cell{s / width, s % width});
    for (int c = 0; c < cells; ++c)
      if (from_s[static_cast<std::size_t>(c)] != kUnreachable) moves_(c, s) = from_s[static_cast<std::size_t>(c)];
  }
}

void WalkingDistances::expected(const std::vector<double>& p, float* out) const {
  const Eigen::Index cells = moves_.rows();
  if (static_cast<Eigen::Index>(p.size()) != cells)
    throw std::invalid_argument("posterior must have " + std::to_string(cells) + " entries, got " + std::to_string(p.size()));
  const Eigen::VectorXd distance = moves_ * Eigen::Map<const Eigen::VectorXd>(p.data(), cells);
  for (Eigen::Index c = 0; c < cells; ++c)
    out[c] = in_region_[static_cast<std::size_t>(c)] ? static_cast<float>(distance[c]) : static_cast<float>(cells);
}

}  // namespace plume
