// N environments stepped in one call, writing into contiguous preallocated buffers, with
// same-step autoreset: after step(), obs holds what to act on next and final_obs keeps the last
// observation of every episode that just ended.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "plume/env.hpp"
#include "plume/export.hpp"

namespace plume {

class PLUME_API VecEnv {
 public:
  // Env i's k-th episode has seed train_episode_seed(seed, i, k) on the training stream, so a
  // given env plays the same episodes whatever num_envs is; on the validation and test streams it
  // is stream_episode_seed(stream, seed, i + k * num_envs), so num_envs envs together play
  // episodes 0, 1, 2, ... of that stream. obs: the caller's (N, C, H, W) float buffer (C = config.channels()), or nullptr.
  // track_distances fills distances() and step_distances() (BFS moves to the source), which
  // costs a BFS per episode with walls: meant for reward shaping in training. model and
  // randomization: as Env's (each episode's world is drawn from its seed).
  VecEnv(const EnvConfig& config, int num_envs, std::uint64_t seed, SeedStream stream = SeedStream::kTrain, float* obs = nullptr,
         bool track_distances = false, const std::optional<EnvConfig>& model = std::nullopt,
         const Randomization& randomization = {});

  // Starts every env on its first episode (k = 0).
  void reset();
  // actions: num_envs values in 0..3, all checked before any env moves.
  void step(const std::int64_t* actions);
  void step(const std::int32_t* actions);
  // Seed of env i's k-th episode (k = 0, 1, ...), by the numbering above.
  std::uint64_t episode_seed_of(int env_index, std::uint64_t episode) const;
  // Continues after a restart from a checkpoint. The caller has put each env back into the episode
  // it was playing (Env::reset with episode_seed_of(i, episodes_started[i] - 1), then the moves
  // made so far); this sets the episode counters, so each autoreset draws the episode that would
  // have come next, and refreshes the per-env arrays. Throws std::invalid_argument, naming the env,
  // when an env is not in a running episode with that seed.
  void resume(const std::uint64_t* episodes_started);

  int num_envs() const { return num_envs_; }
  const EnvConfig& config() const { return config_; }
  SeedStream stream() const { return stream_; }
  std::uint64_t seed() const { return seed_; }
  Env& env(int i) { return *envs_[static_cast<std::size_t>(i)]; }

  float* obs() { return obs_; }
  float* final_obs() { return final_obs_.data(); }
  float* rewards() { return rewards_.data(); }
  std::uint8_t* terminated() { return terminated_.data(); }
  std::uint8_t* truncated() { return truncated_.data(); }
  std::uint8_t* success() { return success_.data(); }
  // Steps so far of the episode the last step belonged to (its length where it just ended).
  std::int32_t* episode_steps() { return episode_steps_.data(); }
  // Seed of the episode the last step belonged to (of the new episode right after reset()).
  std::uint64_t* episode_seeds() { return episode_seeds_.data(); }
  // Episodes each env has started (its current one included): what a checkpoint saves for resume().
  std::uint64_t* episodes_started() { return episodes_started_.data(); }
  bool tracks_distances() const { return track_distances_; }
  // Distance to the source where the last step left the robot (before any autoreset) ...
  std::int32_t* step_distances() { return step_distances_.data(); }
  // ... and from the robot's current cell (the new episode's start where one just began).
  std::int32_t* distances() { return distances_.data(); }

 private:
  template <typename Action>
  void step_impl(const Action* actions);
  std::uint64_t next_seed(int env_index);

  EnvConfig config_;
  int num_envs_;
  std::uint64_t seed_;
  SeedStream stream_;
  int obs_size_;
  std::vector<float> owned_obs_;
  float* obs_;
  std::vector<std::unique_ptr<Env>> envs_;
  std::vector<std::uint64_t> episodes_started_;
  std::vector<float> final_obs_;
  std::vector<float> rewards_;
  std::vector<std::uint8_t> terminated_, truncated_, success_;
  std::vector<std::int32_t> episode_steps_;
  std::vector<std::uint64_t> episode_seeds_;
  bool track_distances_;
  std::vector<std::int32_t> step_distances_, distances_;
};

}  // namespace plume
