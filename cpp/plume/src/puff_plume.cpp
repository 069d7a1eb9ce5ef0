#include "plume/puff_plume.hpp"

#include <algorithm>
#include <cmath>

namespace plume {
namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;
// A puff's kernel beyond 6 of its radii is below exp(-18) of its peak: left out of the sum.
constexpr double kKernelReachSq = 36.0;

enum Corner { kTopLeft = 0, kTopRight = 1, kBottomLeft = 2, kBottomRight = 3 };

}  // namespace

WindField::WindField(const EnvConfig& config, double x_min, double y_min, double x_max, double y_max)
    : speed_(config.wind_speed_mps),
      diffusivity_(config.wind_diffusivity),
      damping_(config.wind_meander_damping),
      bandwidth_(config.wind_meander_bandwidth),
      gain_(config.wind_meander_gain),
      x_min_(x_min),
      y_min_(y_min) {
  // Node spacing at least wind_node_m, so the stability EnvConfig::validate checks holds.
  nx_ = std::max(2, static_cast<int>(std::floor((x_max - x_min) / config.wind_node_m)) + 1);
  ny_ = std::max(2, static_cast<int>(std::floor((y_max - y_min) / config.wind_node_m)) + 1);
  dx_ = (x_max - x_min) / (nx_ - 1);
  dy_ = (y_max - y_min) / (ny_ - 1);
  const std::size_t nodes = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_);
  u_.assign(nodes, 0.0);
  v_.assign(nodes, 0.0);
  next_u_.assign(nodes, 0.0);
  next_v_.assign(nodes, 0.0);
}

void WindField::reset(double wind_angle) {
  // East is +x; the angle counts counter-clockwise with rows (+y) growing south.
  mean_u_ = speed_ * std::cos(wind_angle);
  mean_v_ = -speed_ * std::sin(wind_angle);
  std::fill(u_.begin(), u_.end(), mean_u_);
  std::fill(v_.begin(), v_.end(), mean_v_);
  std::fill(std::begin(noise_), std::end(noise_), 0.0);
  std::fill(std::begin(noise_rate_), std::end(noise_rate_), 0.0);
}

void WindField::advance(double dt, Rng& rng) {
  // Each corner's noise: x'' + 2 damping bandwidth x' + bandwidth^2 x = gain bandwidth^2 white
  // noise, by Euler-Maruyama (so its amplitude does not depend on dt).
  const double w2 = bandwidth_ * bandwidth_;
  const double input = gain_ * w2 * std::sqrt(dt);
  for (int k = 0; k < 8; ++k) {
    const double value = noise_[k], rate = noise_rate_[k];
    noise_[k] = value + dt * rate;
    noise_rate_[k] = rate - dt * (w2 * value + 2.0 * damping_ * bandwidth_ * rate) + input * rng.normal();
  }
  const auto node = [this](int i, int j) { return static_cast<std::size_t>(j) * static_cast<std::size_t>(nx_) + i; };
  // The interior from the previous field ...
  const double half_k = 0.5 * diffusivity_;
  for (int j = 1; j < ny_ - 1; ++j) {
    for (int i = 1; i < nx_ - 1; ++i) {
      const std::size_t n = node(i, j), e = node(i + 1, j), w = node(i - 1, j), s = node(i, j + 1), no = node(i, j - 1);
      const double u = u_[n], v = v_[n];
      // Upwind differences: explicit centred ones (Farrell et al.'s, pompy's) let the advection
      // grow without bound where diffusion is weak; these keep each new value within its
      // neighbours' under EnvConfig::validate's time-step limits.
      const std::size_t upwind_x = u > 0.0 ? w : e, upwind_y = v > 0.0 ? no : s;
      const double sx = u > 0.0 ? 1.0 : -1.0, sy = v > 0.0 ? 1.0 : -1.0;
      const double du_dx = sx * (u - u_[upwind_x]) / dx_, du_dy = sy * (u - u_[upwind_y]) / dy_;
      const double dv_dx = sx * (v - v_[upwind_x]) / dx_, dv_dy = sy * (v - v_[upwind_y]) / dy_;
      const double lap_u = (u_[e] - 2.0 * u + u_[w]) / (dx_ * dx_) + (u_[s] - 2.0 * u + u_[no]) / (dy_ * dy_);
      const double lap_v = (v_[e] - 2.0 * v + v_[w]) / (dx_ * dx_) + (v_[s] - 2.0 * v + v_[no]) / (dy_ * dy_);
      next_u_[n] = u + dt * (-(u * du_dx + v * du_dy) + half_k * lap_u);
      next_v_[n] = v + dt * (-(u * dv_dx + v * dv_dy) + half_k * lap_v);
    }
  }
  // ... and the boundary from the corners' new values, linear along each edge.
  const auto edges = [&](std::vector<double>& field, double mean, const double* corner) {
    const double tl = mean + corner[kTopLeft], tr = mean + corner[kTopRight];
    const double bl = mean + corner[kBottomLeft], br = mean + corner[kBottomRight];
    for (int i = 0; i < nx_; ++i) {
      const double t = static_cast<double>(i) / (nx_ - 1);
      field[node(i, 0)] = tl + t * (tr - tl);
      field[node(i, ny_ - 1)] = bl + t * (br - bl);
    }
    for (int j = 0; j < ny_; ++j) {
      const double t = static_cast<double>(j) / (ny_ - 1);
      field[node(0, j)] = tl + t * (bl - tl);
      field[node(nx_ - 1, j)] = tr + t * (br - tr);
    }
  };
  edges(next_u_, mean_u_, noise_);
  edges(next_v_, mean_v_, noise_ + 4);
  u_.swap(next_u_);
  v_.swap(next_v_);
}

void WindField::velocity(double x, double y, double* u, double* v) const {
  const double fx = std::clamp((x - x_min_) / dx_, 0.0, static_cast<double>(nx_ - 1));
  const double fy = std::clamp((y - y_min_) / dy_, 0.0, static_cast<double>(ny_ - 1));
  const int i = std::min(static_cast<int>(fx), nx_ - 2);
  const int j = std::min(static_cast<int>(fy), ny_ - 2);
  const double tx = fx - i, ty = fy - j;
  const std::size_t n00 = static_cast<std::size_t>(j) * static_cast<std::size_t>(nx_) + i, n10 = n00 + 1;
  const std::size_t n01 = n00 + static_cast<std::size_t>(nx_), n11 = n01 + 1;
  const auto mix = [&](const std::vector<double>& f) {
    return (1.0 - ty) * ((1.0 - tx) * f[n00] + tx * f[n10]) + ty * ((1.0 - tx) * f[n01] + tx * f[n11]);
  };
  *u = mix(u_);
  *v = mix(v_);
}

PuffPlume::PuffPlume(const EnvConfig& config)
    : config_(config),
      x_min_(-config.wind_node_m),
      y_min_(-config.wind_node_m),
      x_max_(config.width * config.cell_m + config.wind_node_m),
      y_max_(config.height * config.cell_m + config.wind_node_m),
      amplitude_(config.puff_amount / std::pow(kTwoPi, 1.5)) {
  wind_ = WindField(config, x_min_, y_min_, x_max_, y_max_);
  x_.reserve(1024);
  y_.reserve(1024);
  r_sq_.reserve(1024);
}

double puff_warmup_s(const EnvConfig& config) {
  return 2.0 * std::hypot(config.height, config.width) * config.cell_m / config.wind_speed_mps;
}

void PuffPlume::reset(const WallMap* walls, bool has_walls, Cell source, double wind_angle, std::uint64_t seed) {
  walls_ = walls;
  has_walls_ = has_walls;
  source_x_ = (source.col + 0.5) * config_.cell_m;
  source_y_ = (source.row + 0.5) * config_.cell_m;
  rng_.reseed(seed);
  wind_.reset(wind_angle);
  x_.clear();
  y_.clear();
  r_sq_.clear();
  const int warmup_steps = static_cast<int>(std::ceil(warmup_s() / config_.step_s));
  for (int s = 0; s < warmup_steps; ++s) advance_step();
  time_s_ = 0.0;
}

void PuffPlume::advance_step() {
  const double dt = config_.step_s / config_.puff_substeps;
  for (int k = 0; k < config_.puff_substeps; ++k) substep(dt);
  time_s_ += config_.step_s;
}

Cell PuffPlume::cell_of(double x, double y) const {
  // Clamped before the conversion: a point off the grid maps to the nearest border cell.
  const double row = std::clamp(std::floor(y / config_.cell_m), 0.0, config_.height - 1.0);
  const double col = std::clamp(std::floor(x / config_.cell_m), 0.0, config_.width - 1.0);
  return {static_cast<int>(row), static_cast<int>(col)};
}

bool PuffPlume::free_at(double x, double y) const {
  if (!has_walls_) return true;
  // Beyond the grid there are no walls (NaN never arises: validate bounds every speed).
  if (!(x >= 0.0 && y >= 0.0 && x < config_.width * config_.cell_m && y < config_.height * config_.cell_m)) return true;
  const Cell c = cell_of(x, y);
  return (*walls_)(c.row, c.col) == 0;
}

void PuffPlume::substep(double dt) {
  wind_.advance(dt, rng_);
  const int room = kMaxPuffs - puffs();
  const int released = std::min(room, rng_.poisson(config_.puff_release_rate * dt));
  const double r0_sq = config_.puff_radius_m * config_.puff_radius_m;
  for (int k = 0; k < released; ++k) {
    x_.push_back(source_x_);
    y_.push_back(source_y_);
    r_sq_.push_back(r0_sq);
  }
  const double jitter = config_.puff_diffusion * std::sqrt(dt);
  const double growth = config_.puff_spread_rate * dt;
  std::size_t kept = 0;
  for (std::size_t p = 0; p < x_.size(); ++p) {
    double u, v, noise_x, noise_y;
    wind_.velocity(x_[p], y_[p], &u, &v);
    rng_.normal_pair(&noise_x, &noise_y);
    const double x_next = x_[p] + u * dt + jitter * noise_x;
    const double y_next = y_[p] + v * dt + jitter * noise_y;
    // A wall stops the move across it, one axis at a time: a puff slides along a wall.
    double x = x_[p], y = y_[p];
    if (free_at(x_next, y)) x = x_next;
    if (free_at(x, y_next)) y = y_next;
    if (x < x_min_ || x > x_max_ || y < y_min_ || y > y_max_) continue;  // gone downwind
    x_[kept] = x;
    y_[kept] = y;
    r_sq_[kept] = r_sq_[p] + growth;
    ++kept;
  }
  x_.resize(kept);
  y_.resize(kept);
  r_sq_.resize(kept);
}

double PuffPlume::concentration(Cell c) const {
  const double xc = (c.col + 0.5) * config_.cell_m, yc = (c.row + 0.5) * config_.cell_m;
  double total = 0.0;
  for (std::size_t p = 0; p < x_.size(); ++p) {
    const double dx = x_[p] - xc, dy = y_[p] - yc, d_sq = dx * dx + dy * dy, r_sq = r_sq_[p];
    if (d_sq > kKernelReachSq * r_sq) continue;
    if (has_walls_) {
      const Cell from = cell_of(x_[p], y_[p]);
      if (from != c && segment_blocked(*walls_, from, c)) continue;
    }
    total += amplitude_ / (r_sq * std::sqrt(r_sq)) * std::exp(-0.5 * d_sq / r_sq);
  }
  return total;
}

double PuffPlume::wind_angle_at(Cell c) const {
  double u, v;
  wind_.velocity((c.col + 0.5) * config_.cell_m, (c.row + 0.5) * config_.cell_m, &u, &v);
  const double angle = std::atan2(-v, u);
  return angle < 0.0 ? angle + kTwoPi : angle;
}

Field PuffPlume::concentration_field() const {
  Field out(config_.height, config_.width);
  for (int r = 0; r < config_.height; ++r)
    for (int c = 0; c < config_.width; ++c) out(r, c) = has_walls_ && (*walls_)(r, c) != 0 ? 0.0 : concentration({r, c});
  return out;
}

}  // namespace plume
