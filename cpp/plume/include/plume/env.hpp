// One gas-source search episode at a time: the paper's Eq. 1 rewards, Eq. 8 readings, and the
// C x H x W observation (C = EnvConfig::channels()) written in place into a buffer that may belong to the caller.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "plume/belief.hpp"
#include "plume/config.hpp"
#include "plume/export.hpp"
#include "plume/grid.hpp"
#include "plume/plume_model.hpp"
#include "plume/puff_plume.hpp"
#include "plume/randomization.hpp"
#include "plume/rng.hpp"

namespace plume {

struct StepResult {
  float reward = 0.0f;
  bool terminated = false;  // crash (off the grid or into a wall) or success
  bool truncated = false;   // episode_length steps without success
  bool success = false;
};

// Observation channels, each H x W, in this order; kBelief with a belief observation,
// kExpectedDistance only with Observation::kBeliefDistance.
enum Channel : int { kTrajectory = 0, kReading = 1, kWind = 2, kWalls = 3, kBelief = 4, kExpectedDistance = 5 };

// Episode seeds fall into disjoint ranges by their top two bits, so training never meets a
// validation or test episode: 00 training, 01 validation, 10 test.
enum class SeedStream : std::uint8_t { kTrain = 0, kValidation = 1, kTest = 2 };
constexpr std::uint64_t kMaxStreamSeed = (1ULL << 30) - 1;   // validation/test `seed` argument
constexpr std::uint64_t kMaxStreamIndex = (1ULL << 32) - 1;  // validation/test episode index

// Validation and test: (stream << 62) | (seed << 32) | index, the same episode for the same
// (seed, index) whoever runs it. Training: a hash of (seed, env_index, episode) in the low 62 bits.
PLUME_API std::uint64_t stream_episode_seed(SeedStream stream, std::uint64_t seed, std::uint64_t index);
PLUME_API std::uint64_t train_episode_seed(std::uint64_t seed, std::uint64_t env_index, std::uint64_t episode);
PLUME_API SeedStream seed_stream_of(std::uint64_t episode_seed);

class PLUME_API Env {
 public:
  // obs: the caller's buffer of config.obs_size() floats, or nullptr for one owned by the Env.
  // The Env owns the buffer's contents from its first reset on: it updates them incrementally.
  // model: the plume parameters and search rules the belief channel reasons with when the world
  // is not the model (the grid size must be the world's); none: the world's own config.
  // randomization: world fields drawn per episode from the episode seed (validated against
  // `config`); the model stays `model`, or `config` as given.
  explicit Env(const EnvConfig& config, float* obs = nullptr, const std::optional<EnvConfig>& model = std::nullopt,
               const Randomization& randomization = {});
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;
  Env(Env&&) = delete;

  // Draws walls, source, start and wind from the episode seed alone, and the readings from a
  // second stream of the same seed, so an episode is the same whatever policy plays it.
  void reset(std::uint64_t episode_seed);
  // Throws std::invalid_argument for an action outside 0..3, std::logic_error after the end.
  StepResult step(int action);

  // The world of the current episode: the config given, with the randomized fields drawn.
  const EnvConfig& config() const { return config_; }
  const EnvConfig& model() const { return model_; }
  const Randomization& randomization() const { return randomization_; }
  const float* obs() const { return obs_; }
  const WallMap& walls() const { return walls_; }
  bool has_walls() const { return has_walls_; }
  Cell source() const { return source_; }
  Cell start() const { return start_; }
  Cell position() const { return position_; }
  double wind_angle() const { return wind_angle_; }
  // The wind direction the robot measured at its latest reading (radians in [0, 2 pi)): the true
  // one unless EnvConfig's wind perturbations are on.
  double measured_wind_angle() const { return measured_wind_angle_; }
  int steps() const { return steps_; }
  bool done() const { return done_; }
  bool started() const { return started_; }
  std::uint64_t episode_seed() const { return episode_seed_; }
  int last_reading() const { return last_reading_; }
  // Moves from the robot to the source around the walls (BFS; Manhattan without walls). For
  // reward shaping and analysis: no policy input.
  int source_distance();

  // Lambda of the current episode at one cell or over the grid (0 on walls): Eq. 4-7's, or the
  // puff plume's or the movie's concentration at this step.
  double expected_reading(Cell c);
  Field expected_reading_field();
  // The movie frame of this step (plume = kMovie); the puff plume (plume = kPuff).
  int movie_frame() const { return movie_frame_; }
  const PuffPlume& puff_plume() const { return puff_; }
  // This episode's puff plume from its first reading as a movie of `frames` frames, one per step,
  // with the wind at every cell: played as a movie world, it gives this episode's readings.
  // Throws std::logic_error unless plume = kPuff and an episode has started.
  Movie record_movie(int frames) const;

 private:
  void draw_layout(Rng& rng);
  void draw_random_walls(Rng& rng);
  bool draw_free_cell(Rng& rng, Cell* out);
  // Breadth-first from `from` through the free cells not yet seen in this epoch (a new epoch
  // first, if asked), marking them seen: how many it reached, or -1 once it reaches stop_at.
  int flood(Cell from, bool new_epoch = false, Cell stop_at = {-1, -1});
  bool reachable(Cell from, Cell to);
  // Walls every free cell outside the largest free region: then each free cell reaches every other.
  void wall_off_pockets();
  void observe_current_cell();
  double reading_mean(Cell c);
  double true_wind_at(Cell c) const;  // the wind angle a sensor at the cell measures, unperturbed

  EnvConfig base_;    // the world as given, before any randomized field is drawn
  EnvConfig config_;  // this episode's world
  EnvConfig model_;
  Randomization randomization_;
  PlumeParams params_;
  std::vector<float> owned_obs_;
  float* obs_;
  int cells_;

  WallMap walls_;
  bool has_walls_ = false;
  PlumeField plume_;
  PuffPlume puff_;       // plume = kPuff only
  int movie_frame_ = 0;  // plume = kMovie only
  Rng reading_rng_;
  Cell source_, start_, position_;
  double wind_angle_ = 0.0;
  float wind_turns_ = 0.0f;
  double measured_wind_angle_ = 0.0;
  SourceBelief belief_;       // fed only with a belief observation
  WalkingDistances walking_;  // filled only with Observation::kBeliefDistance
  Rng perturb_rng_;           // draws only for EnvConfig's perturbations, so unperturbed episodes never touch it
  int steps_ = 0;
  int last_reading_ = 0;
  bool done_ = false;
  bool started_ = false;
  std::uint64_t episode_seed_ = 0;
  std::vector<int> visited_;           // cells with non-zero trajectory/reading/wind entries
  std::vector<std::uint32_t> visits_;  // per cell, this episode
  bool obs_initialised_ = false;
  bool wall_channel_dirty_ = false;    // the wall channel holds the previous episode's walls
  std::vector<int> source_distances_;  // BFS map from the source, filled on first use per episode
  bool source_distances_ready_ = false;
  std::vector<Cell> bfs_queue_;
  std::vector<std::uint32_t> bfs_seen_;
  std::uint32_t bfs_epoch_ = 0;
};

}  // namespace plume
