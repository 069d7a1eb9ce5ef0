#include "plume/vec_env.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace plume {

VecEnv::VecEnv(const EnvConfig& config, int num_envs, std::uint64_t seed, SeedStream stream, float* obs, bool track_distances,
               const std::optional<EnvConfig>& model, const Randomization& randomization)
    : config_(config), num_envs_(num_envs), seed_(seed), stream_(stream), obs_size_(0), track_distances_(track_distances) {
  config_.validate();
  randomization.validate(config_);
  if (num_envs < 1) throw std::invalid_argument("num_envs must be >= 1, got " + std::to_string(num_envs));
  if (stream != SeedStream::kTrain) {
    if (seed > kMaxStreamSeed)
      throw std::invalid_argument("seed must be in 0.." + std::to_string(kMaxStreamSeed) +
                                  " on the validation and test streams, got " + std::to_string(seed));
  }
  obs_size_ = config_.obs_size();
  const auto n = static_cast<std::size_t>(num_envs);
  const auto total = n * static_cast<std::size_t>(obs_size_);
  if (obs == nullptr) {
    owned_obs_.assign(total, 0.0f);
    obs_ = owned_obs_.data();
  } else {
    obs_ = obs;
  }
  envs_.reserve(n);
  for (std::size_t i = 0; i < n; ++i)
    envs_.push_back(std::make_unique<Env>(config_, obs_ + i * static_cast<std::size_t>(obs_size_), model, randomization));
  episodes_started_.assign(n, 0);
  final_obs_.assign(total, 0.0f);
  rewards_.assign(n, 0.0f);
  terminated_.assign(n, 0);
  truncated_.assign(n, 0);
  success_.assign(n, 0);
  episode_steps_.assign(n, 0);
  episode_seeds_.assign(n, 0);
  step_distances_.assign(n, 0);
  distances_.assign(n, 0);
}

std::uint64_t VecEnv::episode_seed_of(int env_index, std::uint64_t episode) const {
  if (env_index < 0 || env_index >= num_envs_)
    throw std::invalid_argument("env index must be in 0.." + std::to_string(num_envs_ - 1) + ", got " +
                                std::to_string(env_index));
  if (stream_ == SeedStream::kTrain) return train_episode_seed(seed_, static_cast<std::uint64_t>(env_index), episode);
  const std::uint64_t index = static_cast<std::uint64_t>(env_index) + episode * static_cast<std::uint64_t>(num_envs_);
  return stream_episode_seed(stream_, seed_, index);
}

std::uint64_t VecEnv::next_seed(int env_index) {
  return episode_seed_of(env_index, episodes_started_[static_cast<std::size_t>(env_index)]++);
}

void VecEnv::resume(const std::uint64_t* episodes_started) {
  for (int i = 0; i < num_envs_; ++i) {
    const Env& env = *envs_[static_cast<std::size_t>(i)];
    const std::string which = "env " + std::to_string(i);
    if (episodes_started[i] < 1) throw std::invalid_argument("episodes_started[" + std::to_string(i) + "] must be >= 1, got 0");
    if (!env.started() || env.done())
      throw std::invalid_argument(which + " is not in a running episode: reset and replay it before resume()");
    const std::uint64_t expected = episode_seed_of(i, episodes_started[i] - 1);
    if (env.episode_seed() != expected)
      throw std::invalid_argument(which + " plays episode seed " + std::to_string(env.episode_seed()) + ", not " +
                                  std::to_string(expected) + ", the seed of its episode " +
                                  std::to_string(episodes_started[i] - 1));
  }
  for (int i = 0; i < num_envs_; ++i) {
    const auto u = static_cast<std::size_t>(i);
    Env& env = *envs_[u];
    episodes_started_[u] = episodes_started[i];
    episode_seeds_[u] = env.episode_seed();
    episode_steps_[u] = env.steps();
    if (track_distances_) distances_[u] = step_distances_[u] = env.source_distance();
  }
  std::fill(rewards_.begin(), rewards_.end(), 0.0f);
  std::fill(terminated_.begin(), terminated_.end(), 0);
  std::fill(truncated_.begin(), truncated_.end(), 0);
  std::fill(success_.begin(), success_.end(), 0);
}

void VecEnv::reset() {
  std::fill(episodes_started_.begin(), episodes_started_.end(), 0);
  for (int i = 0; i < num_envs_; ++i) {
    const std::uint64_t episode_seed = next_seed(i);
    envs_[static_cast<std::size_t>(i)]->reset(episode_seed);
    episode_seeds_[static_cast<std::size_t>(i)] = episode_seed;
    if (track_distances_) distances_[static_cast<std::size_t>(i)] = envs_[static_cast<std::size_t>(i)]->source_distance();
  }
  std::copy(distances_.begin(), distances_.end(), step_distances_.begin());
  std::fill(rewards_.begin(), rewards_.end(), 0.0f);
  std::fill(terminated_.begin(), terminated_.end(), 0);
  std::fill(truncated_.begin(), truncated_.end(), 0);
  std::fill(success_.begin(), success_.end(), 0);
  std::fill(episode_steps_.begin(), episode_steps_.end(), 0);
}

template <typename Action>
void VecEnv::step_impl(const Action* actions) {
  if (!envs_[0]->started()) throw std::logic_error("VecEnv.step() before reset()");
  for (int i = 0; i < num_envs_; ++i) {
    if (actions[i] < 0 || actions[i] >= kNumActions)
      throw std::invalid_argument("actions[" + std::to_string(i) + "] must be in 0..3, got " + std::to_string(actions[i]));
  }
  for (int i = 0; i < num_envs_; ++i) {
    const auto u = static_cast<std::size_t>(i);
    Env& env = *envs_[u];
    episode_seeds_[u] = env.episode_seed();
    const StepResult r = env.step(static_cast<int>(actions[i]));
    rewards_[u] = r.reward;
    terminated_[u] = r.terminated;
    truncated_[u] = r.truncated;
    success_[u] = r.success;
    episode_steps_[u] = env.steps();
    if (track_distances_) step_distances_[u] = env.source_distance();
    if (r.terminated || r.truncated) {
      const float* current = obs_ + u * static_cast<std::size_t>(obs_size_);
      std::copy(current, current + obs_size_, final_obs_.data() + u * static_cast<std::size_t>(obs_size_));
      env.reset(next_seed(i));
    }
    if (track_distances_) distances_[u] = r.terminated || r.truncated ? env.source_distance() : step_distances_[u];
  }
}

void VecEnv::step(const std::int64_t* actions) { step_impl(actions); }
void VecEnv::step(const std::int32_t* actions) { step_impl(actions); }

}  // namespace plume
