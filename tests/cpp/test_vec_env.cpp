// VecEnv: buffers, autoreset, seed streams, and bit-for-bit independence from num_envs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <set>
#include <stdexcept>
#include <vector>

#include "plume/env.hpp"
#include "plume/vec_env.hpp"
#include "test_support.hpp"

namespace {

using plume::Env;
using plume::EnvConfig;
using plume::SeedStream;
using plume::VecEnv;

std::vector<float> slice(const float* buffer, int i, int size) {
  return std::vector<float>(buffer + static_cast<std::size_t>(i) * size, buffer + static_cast<std::size_t>(i + 1) * size);
}

std::vector<float> env_obs(const Env& env) { return std::vector<float>(env.obs(), env.obs() + env.config().obs_size()); }

// ---------------------------------------------------------------------------------------------
// Seed streams

TEST(SeedStreams, StreamSeedLayout) {
  EXPECT_EQ(plume::stream_episode_seed(SeedStream::kValidation, 0, 0), 1ULL << 62);
  EXPECT_EQ(plume::stream_episode_seed(SeedStream::kTest, 0, 0), 2ULL << 62);
  EXPECT_EQ(plume::stream_episode_seed(SeedStream::kTest, 3, 7), (2ULL << 62) | (3ULL << 32) | 7ULL);
  EXPECT_EQ(plume::stream_episode_seed(SeedStream::kValidation, plume::kMaxStreamSeed, plume::kMaxStreamIndex),
            (1ULL << 62) | (plume::kMaxStreamSeed << 32) | plume::kMaxStreamIndex);
  EXPECT_EQ(plume::seed_stream_of(plume::stream_episode_seed(SeedStream::kTest, 5, 9)), SeedStream::kTest);
  EXPECT_EQ(plume::seed_stream_of(plume::stream_episode_seed(SeedStream::kValidation, 5, 9)), SeedStream::kValidation);
}

TEST(SeedStreams, StreamSeedRejectsBadInput) {
  EXPECT_THROW(plume::stream_episode_seed(SeedStream::kTrain, 0, 0), std::invalid_argument);
  EXPECT_THROW(plume::stream_episode_seed(SeedStream::kTest, plume::kMaxStreamSeed + 1, 0), std::invalid_argument);
  EXPECT_THROW(plume::stream_episode_seed(SeedStream::kTest, 0, plume::kMaxStreamIndex + 1), std::invalid_argument);
}

TEST(SeedStreams, TrainingSeedsStayOnTheTrainingStream) {
  std::set<std::uint64_t> seen;
  for (std::uint64_t seed : {0ULL, 1ULL, ~0ULL})
    for (std::uint64_t i = 0; i < 20; ++i)
      for (std::uint64_t k = 0; k < 20; ++k) {
        const std::uint64_t s = plume::train_episode_seed(seed, i, k);
        EXPECT_EQ(plume::seed_stream_of(s), SeedStream::kTrain);
        EXPECT_EQ(s >> 62, 0u);
        seen.insert(s);
      }
  EXPECT_EQ(seen.size(), 3u * 20u * 20u);  // no collisions among (seed, env, episode)
  EXPECT_EQ(plume::train_episode_seed(4, 2, 9), plume::train_episode_seed(4, 2, 9));
}

// ---------------------------------------------------------------------------------------------
// Basics

TEST(VecEnv, ResetStartsEveryEnvOnItsFirstEpisode) {
  const EnvConfig c = EnvConfig::preset("all_random");
  VecEnv venv(c, 5, 31);
  EXPECT_EQ(venv.num_envs(), 5);
  EXPECT_EQ(venv.seed(), 31u);
  EXPECT_EQ(venv.stream(), SeedStream::kTrain);
  venv.reset();
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(venv.episode_seeds()[i], plume::train_episode_seed(31, static_cast<std::uint64_t>(i), 0));
    EXPECT_EQ(venv.env(i).episode_seed(), venv.episode_seeds()[i]);
    EXPECT_EQ(venv.episode_steps()[i], 0);
    EXPECT_EQ(venv.rewards()[i], 0.0f);
    EXPECT_EQ(venv.terminated()[i], 0);
    EXPECT_EQ(venv.truncated()[i], 0);
    EXPECT_EQ(venv.success()[i], 0);
    // Each env writes into its slice of the one contiguous buffer.
    EXPECT_EQ(venv.env(i).obs(), venv.obs() + static_cast<std::size_t>(i) * c.obs_size());
    Env solo(c);
    solo.reset(venv.episode_seeds()[i]);
    EXPECT_EQ(slice(venv.obs(), i, c.obs_size()), env_obs(solo));
  }
}

TEST(VecEnv, CallerBuffer) {
  const EnvConfig c = EnvConfig::preset("no_walls");
  std::vector<float> buffer(3 * static_cast<std::size_t>(c.obs_size()), -1.0f);
  VecEnv venv(c, 3, 2, SeedStream::kTrain, buffer.data());
  EXPECT_EQ(venv.obs(), buffer.data());
  venv.reset();
  VecEnv owned(c, 3, 2);
  owned.reset();
  EXPECT_TRUE(std::equal(buffer.begin(), buffer.end(), owned.obs()));
  const std::int64_t actions[3] = {0, 1, 2};
  venv.step(actions);
  owned.step(actions);
  EXPECT_TRUE(std::equal(buffer.begin(), buffer.end(), owned.obs()));
}

TEST(VecEnv, StepBeforeResetThrows) {
  VecEnv venv(EnvConfig{}, 2, 0);
  const std::int64_t actions[2] = {0, 0};
  EXPECT_THROW(venv.step(actions), std::logic_error);
}

TEST(VecEnv, BadActionsAreAllCheckedBeforeAnyEnvMoves) {
  const EnvConfig c = EnvConfig::preset("no_walls");
  VecEnv venv(c, 3, 4);
  venv.reset();
  const std::vector<float> before(venv.obs(), venv.obs() + 3 * c.obs_size());
  for (const std::int64_t bad : {4LL, -1LL, 1LL << 40}) {
    const std::int64_t actions[3] = {1, 2, bad};
    try {
      venv.step(actions);
      ADD_FAILURE() << "no throw for " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("actions[2]"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(std::to_string(bad)), std::string::npos) << e.what();
    }
  }
  const std::int32_t actions32[3] = {-1, 0, 0};
  EXPECT_THROW(venv.step(actions32), std::invalid_argument);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(venv.env(i).steps(), 0);
  EXPECT_EQ(std::vector<float>(venv.obs(), venv.obs() + 3 * c.obs_size()), before);
}

TEST(VecEnv, Int32AndInt64ActionsAgree) {
  const EnvConfig c = EnvConfig::preset("all_random");
  VecEnv a(c, 4, 8), b(c, 4, 8);
  a.reset();
  b.reset();
  plume::Rng rng(3);
  for (int t = 0; t < 200; ++t) {
    std::int64_t x64[4];
    std::int32_t x32[4];
    for (int i = 0; i < 4; ++i) x32[i] = static_cast<std::int32_t>(x64[i] = rng.below(4));
    a.step(x64);
    b.step(x32);
    ASSERT_TRUE(std::equal(a.obs(), a.obs() + 4 * c.obs_size(), b.obs()));
    ASSERT_TRUE(std::equal(a.rewards(), a.rewards() + 4, b.rewards()));
  }
}

// A restart from a checkpoint: a second VecEnv is put back into the first one's episodes by
// replaying each env's moves so far, then both go on in lockstep, autoresets included.
TEST(VecEnv, ResumeAfterReplayContinuesExactly) {
  EnvConfig c = EnvConfig::preset("all_random");
  const int n = 3;
  VecEnv original(c, n, 21, SeedStream::kTrain, nullptr, /*track_distances=*/true);
  original.reset();
  plume::Rng rng(5);
  std::vector<std::vector<std::int64_t>> moves(n);  // of each env's current episode
  for (int t = 0; t < 150; ++t) {
    std::int64_t actions[n];
    for (int i = 0; i < n; ++i) actions[i] = rng.below(4);
    original.step(actions);
    for (int i = 0; i < n; ++i) {
      moves[i].push_back(actions[i]);
      if (original.terminated()[i] || original.truncated()[i]) moves[i].clear();
    }
  }
  VecEnv restored(c, n, 21, SeedStream::kTrain, nullptr, true);
  const std::vector<std::uint64_t> started(original.episodes_started(), original.episodes_started() + n);
  for (int i = 0; i < n; ++i) {
    restored.env(i).reset(restored.episode_seed_of(i, started[i] - 1));
    for (std::int64_t a : moves[i]) restored.env(i).step(static_cast<int>(a));
  }
  restored.resume(started.data());
  for (int i = 0; i < n; ++i) EXPECT_EQ(restored.distances()[i], original.distances()[i]);
  for (int t = 0; t < 300; ++t) {
    std::int64_t actions[n];
    for (int i = 0; i < n; ++i) actions[i] = rng.below(4);
    original.step(actions);
    restored.step(actions);
    ASSERT_TRUE(std::equal(original.obs(), original.obs() + n * c.obs_size(), restored.obs())) << "step " << t;
    ASSERT_TRUE(std::equal(original.rewards(), original.rewards() + n, restored.rewards()));
    ASSERT_TRUE(std::equal(original.episode_seeds(), original.episode_seeds() + n, restored.episode_seeds()));
    ASSERT_TRUE(std::equal(original.step_distances(), original.step_distances() + n, restored.step_distances()));
  }
}

TEST(VecEnv, ResumeRefusesEnvsNotInTheirEpisode) {
  const EnvConfig c = EnvConfig::preset("no_walls");
  VecEnv venv(c, 2, 4);
  const std::uint64_t first[2] = {1, 1};
  EXPECT_THROW(venv.resume(first), std::invalid_argument);  // never reset
  venv.reset();
  const std::uint64_t none[2] = {1, 0};
  EXPECT_THROW(venv.resume(none), std::invalid_argument);
  const std::uint64_t later[2] = {1, 2};  // env 1 plays its episode 0, not 1
  EXPECT_THROW(venv.resume(later), std::invalid_argument);
  venv.resume(first);
  EXPECT_EQ(venv.episodes_started()[1], 1u);
  EXPECT_THROW(venv.episode_seed_of(2, 0), std::invalid_argument);
}

TEST(VecEnv, ResetTwiceReplaysTheFirstEpisodes) {
  const EnvConfig c = EnvConfig::preset("all_random");
  VecEnv venv(c, 3, 10);
  venv.reset();
  const std::vector<float> first(venv.obs(), venv.obs() + 3 * c.obs_size());
  const std::int64_t actions[3] = {0, 1, 2};
  for (int t = 0; t < 30; ++t) venv.step(actions);
  venv.reset();
  EXPECT_EQ(std::vector<float>(venv.obs(), venv.obs() + 3 * c.obs_size()), first);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(venv.episode_seeds()[i], plume::train_episode_seed(10, i, 0));
}

// ---------------------------------------------------------------------------------------------
// Autoreset against one shadow Env per slot, on the training and the test stream.

void check_against_shadows(const EnvConfig& c, int n, std::uint64_t seed, SeedStream stream, int steps) {
  VecEnv venv(c, n, seed, stream);
  venv.reset();
  std::vector<std::unique_ptr<Env>> shadow;
  std::vector<std::uint64_t> episode(static_cast<std::size_t>(n), 0);
  auto expected_seed = [&](int i, std::uint64_t k) {
    return stream == SeedStream::kTrain ? plume::train_episode_seed(seed, i, k)
                                        : plume::stream_episode_seed(stream, seed, i + k * n);
  };
  for (int i = 0; i < n; ++i) {
    shadow.push_back(std::make_unique<Env>(c));
    ASSERT_EQ(venv.episode_seeds()[i], expected_seed(i, 0));
    shadow[i]->reset(expected_seed(i, 0));
  }
  plume::Rng rng(seed + 1);
  std::vector<std::int64_t> actions(static_cast<std::size_t>(n));
  int endings = 0, successes = 0, truncations = 0, crashes = 0;
  for (int t = 0; t < steps; ++t) {
    for (auto& a : actions) a = rng.below(4);
    venv.step(actions.data());
    for (int i = 0; i < n; ++i) {
      const plume::StepResult r = shadow[i]->step(static_cast<int>(actions[i]));
      ASSERT_EQ(venv.rewards()[i], r.reward);
      ASSERT_EQ(venv.terminated()[i], r.terminated);
      ASSERT_EQ(venv.truncated()[i], r.truncated);
      ASSERT_EQ(venv.success()[i], r.success);
      // The step's episode: its seed and its step count so far.
      ASSERT_EQ(venv.episode_seeds()[i], expected_seed(i, episode[i]));
      ASSERT_EQ(venv.episode_steps()[i], shadow[i]->steps());
      if (r.terminated || r.truncated) {
        ++endings;
        successes += r.success;
        truncations += r.truncated;
        crashes += r.terminated && !r.success;
        // final_obs: the ended episode's last observation; obs: the next episode's first.
        ASSERT_EQ(slice(venv.final_obs(), i, c.obs_size()), env_obs(*shadow[i]));
        shadow[i]->reset(expected_seed(i, ++episode[i]));
        ASSERT_EQ(venv.env(i).episode_seed(), expected_seed(i, episode[i]));
        ASSERT_EQ(venv.env(i).steps(), 0);
      }
      ASSERT_EQ(slice(venv.obs(), i, c.obs_size()), env_obs(*shadow[i])) << "env " << i << " step " << t;
    }
  }
  EXPECT_GT(endings, 20);
  EXPECT_GT(successes, 0);
  EXPECT_GT(crashes, 0);
  if (c.episode_length <= 20) {
    EXPECT_GT(truncations, 0);
  }
}

TEST(VecEnvAutoreset, TrainStreamMatchesShadowEnvs) {
  check_against_shadows(EnvConfig::preset("all_random"), 5, 123, SeedStream::kTrain, 300);
}

TEST(VecEnvAutoreset, TestStreamMatchesShadowEnvs) {
  check_against_shadows(EnvConfig::preset("all_random"), 4, 7, SeedStream::kTest, 300);
}

TEST(VecEnvAutoreset, ValidationStreamWithTruncations) {
  EnvConfig c = EnvConfig::preset("no_walls");
  c.episode_length = 8;
  check_against_shadows(c, 3, 0, SeedStream::kValidation, 300);
}

TEST(VecEnvAutoreset, TestStreamPlaysConsecutiveEpisodes) {
  // N envs together play test episodes 0, 1, 2, ...: env i's k-th episode is index i + k N.
  const int n = 3;
  VecEnv venv(EnvConfig::preset("all_random"), n, 9, SeedStream::kTest);
  venv.reset();
  std::set<std::uint64_t> played;
  std::vector<std::uint64_t> k(n, 0);
  for (int i = 0; i < n; ++i) played.insert(venv.episode_seeds()[i]);
  const std::int64_t up[n] = {0, 0, 0};
  for (int t = 0; t < 200; ++t) {
    venv.step(up);
    for (int i = 0; i < n; ++i)
      if (venv.terminated()[i] || venv.truncated()[i]) {
        ++k[i];
        EXPECT_EQ(venv.env(i).episode_seed(), plume::stream_episode_seed(SeedStream::kTest, 9, i + k[i] * n));
        played.insert(venv.env(i).episode_seed());
      }
  }
  for (std::uint64_t s : played) EXPECT_EQ(plume::seed_stream_of(s), SeedStream::kTest);
  EXPECT_GT(played.size(), 3u * 3u);
}

TEST(VecEnvAutoreset, CrashKeepsTheLastObservation) {
  // Moving up forever: every episode ends with a crash (off the grid or into a wall) or a
  // success; on a crash the final observation equals the one before the step.
  const EnvConfig c = EnvConfig::preset("all_random");
  VecEnv venv(c, 4, 5);
  venv.reset();
  const std::int64_t up[4] = {0, 0, 0, 0};
  int crashes = 0;
  for (int t = 0; t < 100; ++t) {
    const std::vector<float> before(venv.obs(), venv.obs() + 4 * c.obs_size());
    venv.step(up);
    for (int i = 0; i < 4; ++i) {
      if (venv.terminated()[i] && !venv.success()[i]) {
        ++crashes;
        ASSERT_EQ(slice(venv.final_obs(), i, c.obs_size()), slice(before.data(), i, c.obs_size()));
        ASSERT_EQ(venv.rewards()[i], -10.0f);
      }
    }
  }
  EXPECT_GT(crashes, 20);
}

// ---------------------------------------------------------------------------------------------
// Independence from num_envs

struct EnvTrace {
  std::vector<float> obs, final_obs, rewards;
  std::vector<int> flags, steps;
  std::vector<std::uint64_t> seeds;
};

// Env i of a VecEnv of n, actions from Rng(1000 + i), for `steps` steps.
std::vector<EnvTrace> run_vec(const EnvConfig& c, int n, std::uint64_t seed, SeedStream stream, int steps) {
  VecEnv venv(c, n, seed, stream);
  venv.reset();
  std::vector<plume::Rng> rngs;
  for (int i = 0; i < n; ++i) rngs.emplace_back(1000 + i);
  std::vector<EnvTrace> traces(static_cast<std::size_t>(n));
  std::vector<std::int32_t> actions(static_cast<std::size_t>(n));
  for (int t = 0; t < steps; ++t) {
    for (int i = 0; i < n; ++i) actions[i] = static_cast<std::int32_t>(rngs[i].below(4));
    venv.step(actions.data());
    for (int i = 0; i < n; ++i) {
      EnvTrace& tr = traces[i];
      const auto o = slice(venv.obs(), i, c.obs_size());
      tr.obs.insert(tr.obs.end(), o.begin(), o.end());
      tr.rewards.push_back(venv.rewards()[i]);
      tr.flags.push_back(venv.terminated()[i] * 4 + venv.truncated()[i] * 2 + venv.success()[i]);
      tr.steps.push_back(venv.episode_steps()[i]);
      tr.seeds.push_back(venv.episode_seeds()[i]);
      if (venv.terminated()[i] || venv.truncated()[i]) {
        const auto f = slice(venv.final_obs(), i, c.obs_size());
        tr.final_obs.insert(tr.final_obs.end(), f.begin(), f.end());
      }
    }
  }
  return traces;
}

void expect_same(const EnvTrace& a, const EnvTrace& b, int i) {
  EXPECT_EQ(a.obs, b.obs) << "env " << i;
  EXPECT_EQ(a.final_obs, b.final_obs) << "env " << i;
  EXPECT_EQ(a.rewards, b.rewards) << "env " << i;
  EXPECT_EQ(a.flags, b.flags) << "env " << i;
  EXPECT_EQ(a.steps, b.steps) << "env " << i;
  EXPECT_EQ(a.seeds, b.seeds) << "env " << i;
}

TEST(VecEnvDeterminism, TrainStreamIndependentOfNumEnvs) {
  const EnvConfig c = EnvConfig::preset("all_random");
  const auto one = run_vec(c, 1, 77, SeedStream::kTrain, 250);
  const auto three = run_vec(c, 3, 77, SeedStream::kTrain, 250);
  const auto seven = run_vec(c, 7, 77, SeedStream::kTrain, 250);
  expect_same(one[0], seven[0], 0);
  for (int i = 0; i < 3; ++i) expect_same(three[i], seven[i], i);
  // And the envs do differ from each other.
  EXPECT_NE(seven[0].obs, seven[1].obs);
  // Another seed gives other episodes.
  const auto other = run_vec(c, 1, 78, SeedStream::kTrain, 250);
  EXPECT_NE(other[0].seeds, one[0].seeds);
}

TEST(VecEnvDeterminism, SameSeedSameRun) {
  const EnvConfig c = EnvConfig::preset("all_random");
  const auto a = run_vec(c, 4, 5, SeedStream::kTest, 200);
  const auto b = run_vec(c, 4, 5, SeedStream::kTest, 200);
  for (int i = 0; i < 4; ++i) expect_same(a[i], b[i], i);
}

}  // namespace
