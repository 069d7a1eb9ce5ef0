#include "plume/config.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "plume/grid.hpp"
#include "plume/puff_plume.hpp"

namespace plume {
namespace {

template <typename T>
[[noreturn]] void fail(const char* field, const T& value, const std::string& rule) {
  std::ostringstream message;
  message.precision(17);
  message << "EnvConfig." << field << " " << rule << ", got " << value;
  throw std::invalid_argument(message.str());
}

void require_range(const char* field, int value, int lo, int hi) {
  if (value < lo || value > hi) fail(field, value, "must be in " + std::to_string(lo) + ".." + std::to_string(hi));
}

void require_positive(const char* field, double value) {
  if (!std::isfinite(value) || value <= 0.0) fail(field, value, "must be finite and > 0");
}

void require_non_negative(const char* field, double value) {
  if (!std::isfinite(value) || value < 0.0) fail(field, value, "must be finite and >= 0");
}

void require_cell_size(double value) {
  if (value >= kMinCellM && value <= kMaxCellM) return;
  std::ostringstream rule;
  rule << "must be a cell size in metres in " << kMinCellM << ".." << kMaxCellM;
  fail("cell_m", value, rule.str());
}

void require_finite(const char* field, double value) {
  if (!std::isfinite(value)) fail(field, value, "must be finite");
}

// Largest Manhattan distance between two cells of `cells`: the spread of row+col or row-col.
int manhattan_diameter(const std::vector<Cell>& cells) {
  int lo_sum = 1 << 30, hi_sum = -(1 << 30), lo_diff = 1 << 30, hi_diff = -(1 << 30);
  for (const Cell c : cells) {
    lo_sum = std::min(lo_sum, c.row + c.col);
    hi_sum = std::max(hi_sum, c.row + c.col);
    lo_diff = std::min(lo_diff, c.row - c.col);
    hi_diff = std::max(hi_diff, c.row - c.col);
  }
  return cells.empty() ? -1 : std::max(hi_sum - lo_sum, hi_diff - lo_diff);
}

// The largest Manhattan distance from `c` to a cell of a height x width grid.
int farthest_distance(Cell c, int height, int width) {
  return std::max(c.row, height - 1 - c.row) + std::max(c.col, width - 1 - c.col);
}

std::string cell_text(Cell c) { return "(" + std::to_string(c.row) + ", " + std::to_string(c.col) + ")"; }

// Whether a free cell reachable from `from` lies at Manhattan distance >= `distance`.
bool reaches_distance(const WallMap& walls, Cell from, int distance) {
  const std::vector<int> moves = bfs_distances(walls, from);
  for (int i = 0; i < static_cast<int>(moves.size()); ++i)
    if (moves[i] != kUnreachable &&
        manhattan(from, {i / static_cast<int>(walls.cols()), i % static_cast<int>(walls.cols())}) >= distance)
      return true;
  return false;
}

// A fixed wall map must leave a connected pair of free cells far enough apart to start and finish.
void validate_fixed_walls(const EnvConfig& c) {
  const WallMap& walls = c.fixed_walls;
  if (walls.rows() != c.height || walls.cols() != c.width) {
    std::ostringstream shape;
    shape << walls.rows() << " x " << walls.cols();
    fail("fixed_walls", shape.str(), "must be height x width = " + std::to_string(c.height) + " x " + std::to_string(c.width));
  }
  if ((walls > 1).any()) fail("fixed_walls", "a value above 1", "must hold only 0 (free) and 1 (wall)");
  const Cell start{c.start_row, c.start_col};
  const Cell source{c.source_row, c.source_col};
  const bool fixed_start = c.start_mode == StartMode::kFixed;
  const bool fixed_source = c.source_mode == SourceMode::kFixed;
  if (fixed_start && walls(start.row, start.col) != 0)
    fail("start_row/start_col", cell_text(start), "must be a free cell of fixed_walls, not a wall");
  if (fixed_source && walls(source.row, source.col) != 0)
    fail("source_row/source_col", cell_text(source), "must be a free cell of fixed_walls, not a wall");
  if (fixed_start && fixed_source) {
    if (bfs_distances(walls, start)[static_cast<std::size_t>(source.row * c.width + source.col)] == kUnreachable)
      fail("source_row/source_col", cell_text(source),
           "must be reachable from the fixed start " + cell_text(start) + " through free cells");
    return;
  }
  if (fixed_start || fixed_source) {
    if (reaches_distance(walls, fixed_start ? start : source, c.min_start_distance)) return;
    fail("fixed_walls", "this map",
         std::string("must leave a free cell reachable from the fixed ") + (fixed_start ? "start" : "source") +
             " at distance >= min_start_distance");
  }
  std::vector<int> component(static_cast<std::size_t>(c.cells()), -1);
  for (int i = 0; i < c.cells(); ++i) {
    if (walls.data()[i] != 0 || component[i] != -1) continue;
    const std::vector<int> distance = bfs_distances(walls, {i / c.width, i % c.width});
    std::vector<Cell> members;
    for (int j = 0; j < c.cells(); ++j) {
      if (distance[j] == kUnreachable) continue;
      component[j] = i;
      members.push_back({j / c.width, j % c.width});
    }
    if (manhattan_diameter(members) >= c.min_start_distance) return;
  }
  fail("fixed_walls", "this map", "must leave two connected free cells at distance >= min_start_distance");
}

// The puff plume's fields, and the limits its integration needs to stay stable and exact.
void validate_puff(const EnvConfig& c) {
  if (c.puff_substeps < 1 || c.puff_substeps > kMaxPuffSubsteps)
    fail("puff_substeps", c.puff_substeps, "must be in 1.." + std::to_string(kMaxPuffSubsteps));
  require_positive("wind_speed_mps", c.wind_speed_mps);
  require_positive("wind_node_m", c.wind_node_m);
  require_non_negative("wind_diffusivity", c.wind_diffusivity);
  require_non_negative("wind_meander_gain", c.wind_meander_gain);
  require_positive("wind_meander_damping", c.wind_meander_damping);
  require_positive("wind_meander_bandwidth", c.wind_meander_bandwidth);
  require_positive("puff_release_rate", c.puff_release_rate);
  require_positive("puff_amount", c.puff_amount);
  require_positive("puff_radius_m", c.puff_radius_m);
  require_non_negative("puff_spread_rate", c.puff_spread_rate);
  require_non_negative("puff_diffusion", c.puff_diffusion);
  if (c.wind_drift_deg != 0.0)
    fail("wind_drift_deg", c.wind_drift_deg, "must be 0 with plume = puff (the puff plume's wind meanders by itself)");
  const double dt = c.step_s / c.puff_substeps;
  // The corners' noise is stationary with standard deviation gain sqrt(bandwidth / (4 damping)):
  // three of them above the mean bounds the wind a sub-step meets, all but rarely.
  const double fastest =
      c.wind_speed_mps + 3.0 * c.wind_meander_gain * std::sqrt(c.wind_meander_bandwidth / (4.0 * c.wind_meander_damping));
  const double move = fastest * dt + 3.0 * c.puff_diffusion * std::sqrt(dt);
  if (!(move <= c.cell_m)) {
    std::ostringstream rule;
    rule.precision(6);
    rule << "must split step_s = " << c.step_s << " s so that a puff moves at most a cell (" << c.cell_m
         << " m) per sub-step: the wind's mean plus 3 sigma of its meander (" << fastest << " m/s) and 3 sigma of the"
         << " centre-line diffusion move it " << move << " m in " << dt << " s";
    fail("puff_substeps", c.puff_substeps, rule.str());
  }
  // The corners' noise is integrated by explicit Euler, which stays bounded only while a sub-step
  // is short beside the oscillator's time scales (|1 + dt lambda| < 1 for its eigenvalues lambda =
  // bandwidth (-damping +- sqrt(damping^2 - 1))); within a quarter of that limit the noise's spread
  // stays near the continuous one, which the 3-sigma bound above assumes.
  const double z = c.wind_meander_damping, w = c.wind_meander_bandwidth;
  const double euler_limit = z < 1.0 ? 2.0 * z / w : 2.0 / (w * (z + std::sqrt(z * z - 1.0)));
  if (!(dt <= 0.25 * euler_limit)) {
    std::ostringstream rule;
    rule.precision(6);
    rule << "must keep the meander's sub-step " << dt << " s within a quarter of its noise's stability limit (" << euler_limit
         << " s for wind_meander_damping " << z << "): lower it, or raise puff_substeps";
    fail("wind_meander_bandwidth", w, rule.str());
  }
  // The wind field's explicit step stays monotone (each new value a mix of its neighbours') when
  // its advection and its diffusion each take at most half: (|u| + |v|) dt / node <= 1/2 and
  // 2 (K / 2) dt (2 / node^2) <= 1/2.
  if (!(2.0 * fastest * dt / c.wind_node_m <= 0.5))
    fail("wind_node_m", c.wind_node_m,
         "must be at least 4 x the wind's move per sub-step (the mean plus 3 sigma of the meander) for the wind field to "
         "stay stable");
  if (!(c.wind_diffusivity * dt / (c.wind_node_m * c.wind_node_m) <= 0.25)) {
    std::ostringstream rule;
    rule.precision(6);
    rule << "must keep wind_diffusivity x sub-step / wind_node_m^2 <= 0.25 for the wind field to stay stable (sub-step " << dt
         << " s, wind_node_m " << c.wind_node_m << " m)";
    fail("wind_diffusivity", c.wind_diffusivity, rule.str());
  }
  const double extent = std::max(c.height, c.width) * c.cell_m;
  if (!(extent / c.wind_node_m <= kMaxWindNodes))
    fail("wind_node_m", c.wind_node_m, "must leave at most " + std::to_string(kMaxWindNodes) + " wind nodes per side");
  const double warmup_substeps = std::ceil(puff_warmup_s(c) / c.step_s) * c.puff_substeps;
  if (!(warmup_substeps <= kMaxWarmupSubsteps)) {
    std::ostringstream rule;
    rule.precision(6);
    rule << "must let the plume cross the grid's diagonal twice, its warm-up, in at most " << kMaxWarmupSubsteps
         << " sub-steps (it takes " << warmup_substeps << ")";
    fail("wind_speed_mps", c.wind_speed_mps, rule.str());
  }
  // Every puff at its peak on one cell would still give a Poisson mean within the contract.
  const double puff_peak = c.puff_amount / (std::pow(2.0 * 3.141592653589793, 1.5) * std::pow(c.puff_radius_m, 3));
  if (!(kMaxPuffs * puff_peak * c.sensor_gain + c.sensor_background <= kMaxExpectedReading)) {
    std::ostringstream rule;
    rule.precision(6);
    rule << "must keep " << kMaxPuffs << " puffs at their peak, amount / ((2 pi)^1.5 r^3) x sensor_gain + background, at"
         << " most " << kMaxExpectedReading << " (one puff peaks at " << puff_peak << " with puff_radius_m " << c.puff_radius_m
         << ")";
    fail("puff_amount", c.puff_amount, rule.str());
  }
}

void validate_movie(const EnvConfig& c) {
  if (!c.movie) fail("movie", "none", "must be given with plume = movie (a world file's movie = FILE, or plumeseek.load_movie)");
  const Movie& m = *c.movie;
  if (m.height() != c.height || m.width() != c.width) {
    std::ostringstream shape;
    shape << m.height() << " x " << m.width();
    fail("movie", shape.str(), "must be on the world's grid of " + std::to_string(c.height) + " x " + std::to_string(c.width));
  }
  if (static_cast<long long>(m.frames()) < static_cast<long long>(c.episode_length) + 1)
    fail("movie", std::to_string(m.frames()) + " frames",
         "must hold at least episode_length + 1 = " + std::to_string(static_cast<long long>(c.episode_length) + 1) +
             " frames, one per step and one at the start");
  if (c.source_mode != SourceMode::kFixed)
    fail("source_mode", "random", "must be fixed with plume = movie: the movie's source is the episode's");
  if (!(m.peak() * c.sensor_gain + c.sensor_background <= kMaxExpectedReading))
    fail("sensor_gain", c.sensor_gain, "must keep the movie's peak x sensor_gain + background at most 1000000");
}

}  // namespace

Movie::Movie(int frames, int height, int width, std::vector<double> concentration, std::vector<double> wind_angle)
    : frames_(frames),
      height_(height),
      width_(width),
      concentration_(std::move(concentration)),
      wind_angle_(std::move(wind_angle)) {
  if (frames < 1) throw std::invalid_argument("movie: must hold at least one frame, got " + std::to_string(frames));
  if (height < kMinGridSize || height > kMaxGridSize || width < kMinGridSize || width > kMaxGridSize)
    throw std::invalid_argument("movie: frames must be " + std::to_string(kMinGridSize) + ".." + std::to_string(kMaxGridSize) +
                                " cells on each side, got " + std::to_string(height) + " x " + std::to_string(width));
  const std::size_t cells = static_cast<std::size_t>(frames) * static_cast<std::size_t>(height) * static_cast<std::size_t>(width);
  if (concentration_.size() != cells)
    throw std::invalid_argument("movie: the concentration must hold frames x height x width = " + std::to_string(cells) +
                                " values, got " + std::to_string(concentration_.size()));
  if (wind_angle_.size() != static_cast<std::size_t>(frames) && wind_angle_.size() != cells)
    throw std::invalid_argument("movie: the wind must hold one angle per frame (" + std::to_string(frames) +
                                ") or per frame and cell (" + std::to_string(cells) + "), got " +
                                std::to_string(wind_angle_.size()));
  for (std::size_t i = 0; i < cells; ++i) {
    const double value = concentration_[i];
    if (!(std::isfinite(value) && value >= 0.0)) {
      std::ostringstream message;
      message.precision(17);
      message << "movie: every concentration must be finite and >= 0, got " << value << " at frame "
              << i / (static_cast<std::size_t>(height) * width) << ", row " << (i / width) % height << ", column " << i % width;
      throw std::invalid_argument(message.str());
    }
    peak_ = std::max(peak_, value);
  }
  for (const double angle : wind_angle_)
    if (!std::isfinite(angle)) throw std::invalid_argument("movie: every wind angle must be finite");
}

void EnvConfig::validate() const {
  require_range("height", height, kMinGridSize, kMaxGridSize);
  require_range("width", width, kMinGridSize, kMaxGridSize);
  if (observation == Observation::kBeliefDistance && cells() > kMaxDistanceCells)
    throw std::invalid_argument(
        "EnvConfig.observation belief_distance needs height x width <= " + std::to_string(kMaxDistanceCells) +
        " cells (it keeps the walking distance of every pair), got " + std::to_string(height) + " x " + std::to_string(width));
  if (episode_length < 1) fail("episode_length", episode_length, "must be >= 1");
  require_cell_size(cell_m);
  require_non_negative("a_w", a_w);
  require_non_negative("a_d", a_d);
  require_positive("a_c", a_c);
  require_positive("a_r", a_r);
  require_non_negative("a_s", a_s);
  if (!(a_s * (1.0 + 1.0 / a_r) <= kMaxExpectedReading)) {
    std::ostringstream rule;
    rule.precision(17);
    rule << "must keep the peak expected reading a_s (1 + 1 / a_r) at most " << kMaxExpectedReading << " (a_r = " << a_r << ")";
    fail("a_s", a_s, rule.str());
  }
  if (plume != PlumeKind::kModel) require_positive("step_s", step_s);
  if (plume == PlumeKind::kPuff) validate_puff(*this);
  require_finite("wind_offset_deg", wind_offset_deg);
  require_non_negative("wind_noise_deg", wind_noise_deg);
  require_non_negative("wind_drift_deg", wind_drift_deg);
  require_non_negative("sensor_background", sensor_background);
  require_non_negative("sensor_gain", sensor_gain);
  if (!(sensor_dropout >= 0.0 && sensor_dropout <= 1.0))
    fail("sensor_dropout", sensor_dropout, "must be a probability in [0, 1]");
  if (!(sensor_gain * a_s * (1.0 + 1.0 / a_r) + sensor_background <= kMaxExpectedReading))
    fail("sensor_gain", sensor_gain, "must keep the peak expected reading gain a_s (1 + 1 / a_r) + background at most 1000000");
  require_finite("reward_success", reward_success);
  require_finite("reward_failure", reward_failure);
  require_finite("reward_step", reward_step);
  if (success_distance < 0) fail("success_distance", success_distance, "must be >= 0");
  if (min_start_distance <= success_distance)
    fail("min_start_distance", min_start_distance, "must exceed success_distance (" + std::to_string(success_distance) + ")");
  if (min_start_distance > height + width - 2)
    fail("min_start_distance", min_start_distance, "must be at most height + width - 2 = " + std::to_string(height + width - 2));
  if (start_mode == StartMode::kFixed) {
    require_range("start_row", start_row, 0, height - 1);
    require_range("start_col", start_col, 0, width - 1);
    // Without this, reset() could never draw a source far enough away and would throw.
    const int farthest = farthest_distance({start_row, start_col}, height, width);
    if (min_start_distance > farthest)
      fail("min_start_distance", min_start_distance,
           "must be at most the farthest distance from the fixed start = " + std::to_string(farthest));
  }
  if (source_mode == SourceMode::kFixed) {
    require_range("source_row", source_row, 0, height - 1);
    require_range("source_col", source_col, 0, width - 1);
    const int farthest = farthest_distance({source_row, source_col}, height, width);
    if (min_start_distance > farthest)
      fail("min_start_distance", min_start_distance,
           "must be at most the farthest distance from the fixed source = " + std::to_string(farthest));
    const Cell start{start_row, start_col}, source{source_row, source_col};
    if (start_mode == StartMode::kFixed && manhattan(start, source) < min_start_distance)
      fail("source_row/source_col", cell_text(source),
           "must be at distance >= min_start_distance (" + std::to_string(min_start_distance) + ") from the fixed start " +
               cell_text(start));
  }
  if (wall_mode == WallMode::kRandom) {
    if (wall_segments_min < 0) fail("wall_segments_min", wall_segments_min, "must be >= 0");
    if (wall_segments_max < wall_segments_min)
      fail("wall_segments_max", wall_segments_max, "must be >= wall_segments_min (" + std::to_string(wall_segments_min) + ")");
    if (wall_segments_max > height * width) fail("wall_segments_max", wall_segments_max, "must be <= height * width");
    require_range("wall_length_min", wall_length_min, 1, std::min(height, width));
    if (wall_length_max < wall_length_min)
      fail("wall_length_max", wall_length_max, "must be >= wall_length_min (" + std::to_string(wall_length_min) + ")");
  }
  if (wall_mode == WallMode::kFixed) validate_fixed_walls(*this);
  if (plume == PlumeKind::kMovie) validate_movie(*this);
}

const std::vector<std::string>& EnvConfig::paper_preset_names() {
  static const std::vector<std::string> names = {"all_random", "no_walls", "fixed_start"};
  return names;
}

const std::vector<std::string>& EnvConfig::preset_names() {
  static const std::vector<std::string> names = {"all_random", "no_walls", "fixed_start", "room", "hall", "warehouse"};
  return names;
}

EnvConfig EnvConfig::preset(const std::string& name) {
  EnvConfig config;
  if (name == "all_random") return config;
  if (name == "no_walls") {
    config.wall_mode = WallMode::kNone;
    return config;
  }
  if (name == "fixed_start") {
    config.wall_mode = WallMode::kNone;
    config.start_mode = StartMode::kFixed;
    config.start_row = 3;
    config.start_col = 3;
    return config;
  }
  if (name == "room") return config.at_size(20, 20, 0.5);  // all_random's room at finer cells
  if (name == "hall") return preset("no_walls").at_size(40, 40, 1.0);
  if (name == "warehouse") return config.at_size(40, 40, 1.0);
  std::string known;
  for (const std::string& n : preset_names()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown preset '" + name + "': expected one of " + known);
}

EnvConfig EnvConfig::at_size(int new_height, int new_width, double new_cell_m) const {
  if (wall_mode == WallMode::kFixed || start_mode == StartMode::kFixed || source_mode == SourceMode::kFixed)
    throw std::invalid_argument(
        "at_size: a world with fixed walls, start or source belongs to its grid; give a world with random ones");
  EnvConfig out = *this;
  out.height = new_height;
  out.width = new_width;
  out.cell_m = new_cell_m;
  require_range("height", new_height, kMinGridSize, kMaxGridSize);
  require_range("width", new_width, kMinGridSize, kMaxGridSize);
  require_cell_size(new_cell_m);
  // Lengths in cells here, as cells of the new size: the same metres.
  const double length_scale = cell_m / new_cell_m;
  const auto in_new_cells = [&](int cells_here, int at_least) {
    return std::max(at_least, static_cast<int>(std::lround(cells_here * length_scale)));
  };
  out.success_distance = in_new_cells(success_distance, 0);
  out.min_start_distance = std::max(out.success_distance + 1, in_new_cells(min_start_distance, 1));
  const double area_scale = (static_cast<double>(new_height) * new_width * new_cell_m * new_cell_m) /
                            (static_cast<double>(height) * width * cell_m * cell_m);
  out.episode_length =
      static_cast<int>(std::lround(episode_length * static_cast<double>(new_height + new_width) / (height + width)));
  // A puff's diffusive move per sub-step grows as the root of the sub-step: cells k times finer
  // take k^2 times the sub-steps for a puff still to move at most a cell in one.
  if (new_cell_m < cell_m) {
    const double finer = length_scale * length_scale * puff_substeps;
    out.puff_substeps = static_cast<int>(std::min<double>(kMaxPuffSubsteps, std::ceil(finer - 1e-9)));
  }
  if (wall_mode == WallMode::kRandom) {
    out.wall_segments_min = static_cast<int>(std::lround(wall_segments_min * area_scale));
    out.wall_segments_max = std::max(out.wall_segments_min, static_cast<int>(std::lround(wall_segments_max * area_scale)));
    out.wall_length_min = std::min(std::min(new_height, new_width), in_new_cells(wall_length_min, 1));
    out.wall_length_max = std::max(out.wall_length_min, in_new_cells(wall_length_max, 1));
    out.free_connected = true;
  }
  out.validate();
  return out;
}

}  // namespace plume
