#include "plume/env.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace plume {
namespace {

constexpr int kMaxLayoutAttempts = 10000;
constexpr int kMaxCellDraws = 1000;
constexpr double kTwoPi = 6.283185307179586476925286766559;
// Domain separation of the streams drawn from one episode seed.
constexpr std::uint64_t kLayoutStream = 0x6c61796f75745f5fULL;
constexpr std::uint64_t kReadingStream = 0x72656164696e6773ULL;
constexpr std::uint64_t kPerturbStream = 0x7065727475726221ULL;
constexpr std::uint64_t kPuffStream = 0x7075666670756666ULL;
constexpr double kRadiansPerDegree = kTwoPi / 360.0;

double wrapped_angle(double angle) {
  angle = std::fmod(angle, kTwoPi);
  return angle < 0.0 ? angle + kTwoPi : angle;
}

float turns_of(double angle) {
  const float turns = static_cast<float>(angle / kTwoPi);
  return turns >= 1.0f ? 0.0f : turns;  // float rounding of angles just below 2 pi
}

const EnvConfig& validated(const EnvConfig& config, const Randomization& randomization) {
  config.validate();
  randomization.validate(config);
  return config;
}

EnvConfig validated_model(const EnvConfig& world, const std::optional<EnvConfig>& model) {
  if (!model) return world;
  model->validate();
  if (model->height != world.height || model->width != world.width)
    throw std::invalid_argument("the model's grid must be the world's " + std::to_string(world.height) + " x " +
                                std::to_string(world.width) + ", got " + std::to_string(model->height) + " x " +
                                std::to_string(model->width));
  return *model;
}

}  // namespace

std::uint64_t stream_episode_seed(SeedStream stream, std::uint64_t seed, std::uint64_t index) {
  if (stream == SeedStream::kTrain)
    throw std::invalid_argument("stream_episode_seed: use train_episode_seed for the training stream");
  if (seed > kMaxStreamSeed)
    throw std::invalid_argument("seed must be in 0.." + std::to_string(kMaxStreamSeed) + ", got " + std::to_string(seed));
  if (index > kMaxStreamIndex)
    throw std::invalid_argument("episode index must be in 0.." + std::to_string(kMaxStreamIndex) + ", got " +
                                std::to_string(index));
  return (static_cast<std::uint64_t>(stream) << 62) | (seed << 32) | index;
}

std::uint64_t train_episode_seed(std::uint64_t seed, std::uint64_t env_index, std::uint64_t episode) {
  const std::uint64_t h = splitmix64(splitmix64(splitmix64(seed) ^ env_index) ^ episode);
  return h & ((1ULL << 62) - 1);
}

SeedStream seed_stream_of(std::uint64_t episode_seed) { return static_cast<SeedStream>(episode_seed >> 62); }

Env::Env(const EnvConfig& config, float* obs, const std::optional<EnvConfig>& model, const Randomization& randomization)
    : base_(validated(config, randomization)),
      config_(config),
      model_(validated_model(config, model)),
      randomization_(randomization),
      params_(PlumeParams::from(config)),
      cells_(config.cells()),
      walls_(WallMap::Zero(config.height, config.width)),
      plume_(params_, config.height, config.width),
      puff_(config.plume == PlumeKind::kPuff ? PuffPlume(config) : PuffPlume()),
      visits_(static_cast<std::size_t>(config.cells()), 0),
      bfs_seen_(static_cast<std::size_t>(config.cells()), 0) {
  if (obs == nullptr) {
    owned_obs_.assign(static_cast<std::size_t>(config_.obs_size()), 0.0f);
    obs_ = owned_obs_.data();
  } else {
    obs_ = obs;
  }
  bfs_queue_.reserve(static_cast<std::size_t>(cells_));
  // An episode visits at most episode_length + 1 cells (in 64 bits: episode_length may be INT_MAX).
  visited_.reserve(static_cast<std::size_t>(std::min<std::int64_t>(cells_, std::int64_t{config_.episode_length} + 1)));
}

bool Env::draw_free_cell(Rng& rng, Cell* out) {
  for (int i = 0; i < kMaxCellDraws; ++i) {
    const Cell c{rng.between(0, config_.height - 1), rng.between(0, config_.width - 1)};
    if (walls_(c.row, c.col) == 0) {
      *out = c;
      return true;
    }
  }
  return false;
}

void Env::draw_random_walls(Rng& rng) {
  walls_.setZero();
  const int segments = rng.between(config_.wall_segments_min, config_.wall_segments_max);
  for (int s = 0; s < segments; ++s) {
    const bool horizontal = rng.below(2) == 0;
    const int extent = horizontal ? config_.width : config_.height;
    const int length = rng.between(config_.wall_length_min, std::min(config_.wall_length_max, extent));
    if (horizontal) {
      const int row = rng.between(0, config_.height - 1);
      const int col = rng.between(0, config_.width - length);
      walls_.row(row).segment(col, length).setConstant(1);
    } else {
      const int row = rng.between(0, config_.height - length);
      const int col = rng.between(0, config_.width - 1);
      walls_.col(col).segment(row, length).setConstant(1);
    }
  }
}

int Env::flood(Cell from, bool new_epoch, Cell stop_at) {
  if (new_epoch && ++bfs_epoch_ == 0) {
    std::fill(bfs_seen_.begin(), bfs_seen_.end(), 0);
    bfs_epoch_ = 1;
  }
  bfs_queue_.clear();
  bfs_queue_.push_back(from);
  bfs_seen_[static_cast<std::size_t>(from.row * config_.width + from.col)] = bfs_epoch_;
  for (std::size_t head = 0; head < bfs_queue_.size(); ++head) {
    const Cell c = bfs_queue_[head];
    if (c == stop_at) return -1;
    for (int a = 0; a < kNumActions; ++a) {
      const Cell n = moved(c, a);
      if (!is_free(walls_, n)) continue;
      auto& seen = bfs_seen_[static_cast<std::size_t>(n.row * config_.width + n.col)];
      if (seen == bfs_epoch_) continue;
      seen = bfs_epoch_;
      bfs_queue_.push_back(n);
    }
  }
  return static_cast<int>(bfs_queue_.size());
}

bool Env::reachable(Cell from, Cell to) { return flood(from, /*new_epoch=*/true, to) < 0; }

void Env::wall_off_pockets() {
  // One pass over the free regions finds the largest (the first of equals in row-major order) ...
  int largest_seed = -1, largest_size = 0;
  if (++bfs_epoch_ == 0) {
    std::fill(bfs_seen_.begin(), bfs_seen_.end(), 0);
    bfs_epoch_ = 1;
  }
  const std::uint32_t labelled = bfs_epoch_;
  for (int i = 0; i < cells_; ++i) {
    if (walls_.data()[i] != 0 || bfs_seen_[static_cast<std::size_t>(i)] == labelled) continue;
    const int size = flood({i / config_.width, i % config_.width});
    if (size > largest_size) {
      largest_size = size;
      largest_seed = i;
    }
  }
  if (largest_seed < 0) return;
  // ... and a second from it marks what stays free.
  flood({largest_seed / config_.width, largest_seed % config_.width}, /*new_epoch=*/true);
  for (int i = 0; i < cells_; ++i)
    if (walls_.data()[i] == 0 && bfs_seen_[static_cast<std::size_t>(i)] != bfs_epoch_) walls_.data()[i] = 1;
}

void Env::draw_layout(Rng& rng) {
  for (int attempt = 0; attempt < kMaxLayoutAttempts; ++attempt) {
    switch (config_.wall_mode) {
      case WallMode::kNone:
        has_walls_ = false;
        break;  // walls_ stays all zero
      case WallMode::kFixed:
        walls_ = config_.fixed_walls;
        has_walls_ = (walls_ != 0).any();
        break;
      case WallMode::kRandom:
        draw_random_walls(rng);
        has_walls_ = (walls_ != 0).any();
        if (config_.free_connected && has_walls_) wall_off_pockets();
        break;
    }
    if (config_.source_mode == SourceMode::kFixed) {
      source_ = {config_.source_row, config_.source_col};
      if (walls_(source_.row, source_.col) != 0) continue;
    } else if (!draw_free_cell(rng, &source_)) {
      continue;
    }
    if (config_.start_mode == StartMode::kFixed) {
      start_ = {config_.start_row, config_.start_col};
      if (walls_(start_.row, start_.col) != 0) continue;
    } else if (!draw_free_cell(rng, &start_)) {
      continue;
    }
    if (manhattan(start_, source_) < config_.min_start_distance) continue;
    if (has_walls_ && !reachable(start_, source_)) continue;
    wind_angle_ = rng.uniform() * kTwoPi;
    return;
  }
  throw std::runtime_error("could not draw a valid episode (free, reachable source and start at distance >= " +
                           std::to_string(config_.min_start_distance) + ") in " + std::to_string(kMaxLayoutAttempts) +
                           " attempts: check the wall and start settings");
}

void Env::reset(std::uint64_t episode_seed) {
  if (!randomization_.empty()) {
    config_ = randomization_.draw(base_, episode_seed);
    params_ = PlumeParams::from(config_);
    plume_.set_params(params_);
  }
  Rng layout_rng(splitmix64(episode_seed ^ kLayoutStream));
  draw_layout(layout_rng);
  if (config_.plume == PlumeKind::kPuff) {
    puff_.reset(&walls_, has_walls_, source_, wind_angle_, splitmix64(episode_seed ^ kPuffStream));
  } else if (config_.plume == PlumeKind::kMovie) {
    // The seed picks where in the movie the episode starts; the wind is the movie's.
    movie_frame_ = layout_rng.between(0, config_.movie->frames() - config_.episode_length - 1);
    wind_angle_ = wrapped_angle(config_.movie->wind_at(movie_frame_, source_.row, source_.col));
  }
  reading_rng_.reseed(splitmix64(episode_seed ^ kReadingStream));
  episode_seed_ = episode_seed;
  plume_.set_episode(&walls_, has_walls_, source_, wind_angle_);
  wind_turns_ = turns_of(wind_angle_);
  perturb_rng_.reseed(splitmix64(episode_seed ^ kPerturbStream));
  position_ = start_;
  source_distances_ready_ = false;
  steps_ = 0;
  done_ = false;
  started_ = true;

  // Channels 0-2 are non-zero only at cells the last episode visited: clear just those (a full
  // clear on the first reset), and rewrite the wall channel only when there are walls to change.
  if (visited_.empty() && !obs_initialised_) {
    std::fill(obs_, obs_ + config_.obs_size(), 0.0f);
    obs_initialised_ = true;
  }
  for (const int i : visited_) {
    visits_[static_cast<std::size_t>(i)] = 0;
    obs_[kTrajectory * cells_ + i] = 0.0f;
    obs_[kReading * cells_ + i] = 0.0f;
    obs_[kWind * cells_ + i] = 0.0f;
  }
  visited_.clear();
  float* wall_channel = obs_ + kWalls * cells_;
  if (has_walls_ || wall_channel_dirty_) {
    for (int i = 0; i < cells_; ++i) wall_channel[i] = walls_.data()[i] != 0 ? 1.0f : 0.0f;
    wall_channel_dirty_ = has_walls_;
  }
  observe_current_cell();
}

double Env::reading_mean(Cell c) {
  switch (config_.plume) {
    case PlumeKind::kPuff:
      return puff_.concentration(c);
    case PlumeKind::kMovie:
      return config_.movie->at(movie_frame_, c.row, c.col);
    default:
      return plume_.at(c);
  }
}

double Env::true_wind_at(Cell c) const {
  switch (config_.plume) {
    case PlumeKind::kPuff:
      return puff_.wind_angle_at(c);
    case PlumeKind::kMovie:
      return wrapped_angle(config_.movie->wind_at(movie_frame_, c.row, c.col));
    default:
      return wind_angle_;
  }
}

void Env::observe_current_cell() {
  const int i = position_.row * config_.width + position_.col;
  const double lambda = reading_mean(position_);
  const double true_wind = true_wind_at(position_);
  float wind = config_.plume == PlumeKind::kModel ? wind_turns_ : turns_of(true_wind);
  if (!config_.perturbed()) {
    last_reading_ = reading_rng_.poisson(lambda);
    measured_wind_angle_ = true_wind;
  } else {
    // Drawn whatever the dropout, so a dropout does not shift the readings that follow.
    last_reading_ = reading_rng_.poisson(config_.sensor_gain * lambda + config_.sensor_background);
    if (config_.sensor_dropout > 0.0 && perturb_rng_.uniform() < config_.sensor_dropout) last_reading_ = 0;
    double measured = true_wind + config_.wind_offset_deg * kRadiansPerDegree;
    if (config_.wind_noise_deg > 0.0) measured += config_.wind_noise_deg * kRadiansPerDegree * perturb_rng_.normal();
    measured_wind_angle_ = wrapped_angle(measured);
    wind = turns_of(measured_wind_angle_);
  }
  if (visits_[static_cast<std::size_t>(i)]++ == 0) visited_.push_back(i);
  obs_[kTrajectory * cells_ + i] =
      config_.trajectory == TrajectoryEncoding::kPaper ? kCurrentCell : -static_cast<float>(visits_[static_cast<std::size_t>(i)]);
  obs_[kReading * cells_ + i] = static_cast<float>(last_reading_);
  obs_[kWind * cells_ + i] = wind;
  if (config_.observes_belief()) {
    // What the robot can compute: the prior from its start and the wind it measured there.
    const bool distances = config_.observation == Observation::kBeliefDistance;
    if (steps_ == 0) {
      belief_.reset(model_, walls_, position_, measured_wind_angle_);
      if (distances) walking_.reset(walls_, position_);
    }
    belief_.observe(position_, last_reading_);
    const std::vector<double>& p = belief_.probabilities();
    float* channel = obs_ + kBelief * cells_;
    for (int c = 0; c < cells_; ++c) channel[c] = static_cast<float>(p[static_cast<std::size_t>(c)]);
    if (distances) walking_.expected(p, obs_ + kExpectedDistance * cells_);
  }
}

StepResult Env::step(int action) {
  if (action < 0 || action >= kNumActions) throw std::invalid_argument("action must be in 0..3, got " + std::to_string(action));
  if (!started_) throw std::logic_error("step() before reset()");
  if (done_) throw std::logic_error("step() after the episode ended: call reset() first");
  ++steps_;
  StepResult result;
  // Time runs on whatever the robot does.
  if (config_.plume == PlumeKind::kPuff) puff_.advance_step();
  if (config_.plume == PlumeKind::kMovie) ++movie_frame_;
  if (config_.wind_drift_deg > 0.0) {  // the true wind turns: the plume follows it
    wind_angle_ = wrapped_angle(wind_angle_ + config_.wind_drift_deg * kRadiansPerDegree * perturb_rng_.normal());
    wind_turns_ = turns_of(wind_angle_);
    plume_.set_episode(&walls_, has_walls_, source_, wind_angle_);
  }
  const Cell next = moved(position_, action);
  if (!is_free(walls_, next)) {
    // A crash leaves the robot, and the observation, where they were.
    result.reward = static_cast<float>(config_.reward_failure);
    result.terminated = true;
    done_ = true;
    return result;
  }
  const int here = position_.row * config_.width + position_.col;
  obs_[kTrajectory * cells_ + here] = config_.trajectory == TrajectoryEncoding::kPaper
                                          ? kVisitedCell
                                          : static_cast<float>(visits_[static_cast<std::size_t>(here)]);
  position_ = next;
  observe_current_cell();
  if (manhattan(position_, source_) <= config_.success_distance) {
    result.reward = static_cast<float>(config_.reward_success);
    result.terminated = true;
    result.success = true;
  } else if (steps_ >= config_.episode_length) {
    result.reward = static_cast<float>(config_.reward_failure);
    result.truncated = true;
  } else {
    result.reward = static_cast<float>(config_.reward_step);
  }
  done_ = result.terminated || result.truncated;
  return result;
}

int Env::source_distance() {
  if (!started_) throw std::logic_error("source_distance() before reset()");
  if (!has_walls_) return manhattan(position_, source_);
  if (!source_distances_ready_) {
    source_distances_ = bfs_distances(walls_, source_);
    source_distances_ready_ = true;
  }
  return source_distances_[static_cast<std::size_t>(position_.row * config_.width + position_.col)];
}

Movie Env::record_movie(int frames) const {
  if (config_.plume != PlumeKind::kPuff) throw std::logic_error("record_movie: the world's plume is not a puff plume");
  if (!started_) throw std::logic_error("record_movie() before reset()");
  if (frames < 1) throw std::invalid_argument("record_movie: frames must be >= 1, got " + std::to_string(frames));
  PuffPlume plume(config_);
  plume.reset(&walls_, has_walls_, source_, wind_angle_, splitmix64(episode_seed_ ^ kPuffStream));
  const std::size_t cells = static_cast<std::size_t>(cells_);
  std::vector<double> concentration(static_cast<std::size_t>(frames) * cells), wind(concentration.size());
  for (int frame = 0; frame < frames; ++frame) {
    const Field field = plume.concentration_field();
    for (int i = 0; i < cells_; ++i) {
      concentration[frame * cells + i] = field.data()[i];
      wind[frame * cells + i] = plume.wind_angle_at({i / config_.width, i % config_.width});
    }
    plume.advance_step();
  }
  return Movie(frames, config_.height, config_.width, std::move(concentration), std::move(wind));
}

double Env::expected_reading(Cell c) {
  if (!started_) throw std::logic_error("expected_reading() before reset()");
  if (!in_bounds(walls_, c))
    throw std::invalid_argument("cell (" + std::to_string(c.row) + ", " + std::to_string(c.col) + ") is off the " +
                                std::to_string(config_.height) + " x " + std::to_string(config_.width) + " grid");
  if (config_.plume != PlumeKind::kModel && walls_(c.row, c.col) != 0) return 0.0;
  return reading_mean(c);
}

Field Env::expected_reading_field() {
  if (!started_) throw std::logic_error("expected_reading_field() before reset()");
  switch (config_.plume) {
    case PlumeKind::kPuff:
      return puff_.concentration_field();
    case PlumeKind::kMovie: {
      Field out(config_.height, config_.width);
      for (int r = 0; r < config_.height; ++r)
        for (int c = 0; c < config_.width; ++c) out(r, c) = walls_(r, c) != 0 ? 0.0 : config_.movie->at(movie_frame_, r, c);
      return out;
    }
    default:
      return plume_.field();
  }
}

}  // namespace plume
