// Env and VecEnv reset and step with arbitrary action sequences (fixed wall maps included), Env
// also under arbitrary domain randomization: every step keeps the rules; a bad action or a step
// after the end is refused, never played; every drawn world is valid and inside its ranges.
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "fuzz_support.hpp"
#include "plume/vec_env.hpp"

namespace {

// Up to three ranges of any fields and values; nullopt when they are refused (and then Env refuses them too).
std::optional<plume::Randomization> fuzzed_randomization(const plume::EnvConfig& config, FuzzedDataProvider& in) {
  std::vector<plume::FieldRange> ranges;
  const std::vector<std::string>& fields = plume::Randomization::field_names();
  for (int i = in.ConsumeIntegralInRange(0, 3); i > 0; --i)
    ranges.push_back({fields[in.ConsumeIntegralInRange<std::size_t>(0, fields.size() - 1)], plume_fuzz::any_double(in),
                      plume_fuzz::any_double(in)});
  try {
    plume::Randomization randomization(ranges);
    randomization.validate(config);
    return randomization;
  } catch (const std::invalid_argument&) {
    bool refused = false;
    try {
      plume::Env env(config, nullptr, std::nullopt, plume::Randomization(ranges));
    } catch (const std::invalid_argument&) {
      refused = true;
    }
    FUZZ_CHECK(refused);
    return std::nullopt;
  }
}

// The field a range draws, looked up independently of the library's own table.
double drawn_value(const plume::EnvConfig& c, const std::string& field) {
  if (field == "a_w") return c.a_w;
  if (field == "a_d") return c.a_d;
  if (field == "a_s") return c.a_s;
  if (field == "wind_offset_deg") return c.wind_offset_deg;
  if (field == "wind_noise_deg") return c.wind_noise_deg;
  if (field == "wind_drift_deg") return c.wind_drift_deg;
  if (field == "sensor_background") return c.sensor_background;
  if (field == "sensor_gain") return c.sensor_gain;
  FUZZ_CHECK(field == "sensor_dropout");
  return c.sensor_dropout;
}

void check_drawn_world(const plume::Env& env) {
  env.config().validate();  // throws, and the fuzzer reports it, if a draw left the valid values
  for (const plume::FieldRange& r : env.randomization().ranges()) {
    const double value = drawn_value(env.config(), r.field);
    FUZZ_CHECK(r.low <= value && value <= r.high);
  }
}

void fuzz_env(const plume::EnvConfig& config, FuzzedDataProvider& in) {
  const std::optional<plume::Randomization> randomization = fuzzed_randomization(config, in);
  if (!randomization) return;
  plume::Env env(config, nullptr, std::nullopt, *randomization);
  for (int episode = 0; episode < 3 && in.remaining_bytes() > 0; ++episode) {
    if (!plume_fuzz::reset_or_give_up(env, in.ConsumeIntegral<std::uint64_t>())) return;
    check_drawn_world(env);
    plume_fuzz::check_reset(env);
    while (!env.done() && in.remaining_bytes() > 0) {
      const int action = in.ConsumeIntegralInRange(-2, plume::kNumActions + 1);
      const plume::Cell before = env.position();
      if (action < 0 || action >= plume::kNumActions) {
        bool refused = false;
        try {
          env.step(action);
        } catch (const std::invalid_argument&) {
          refused = true;
        }
        FUZZ_CHECK(refused && env.position() == before);
        continue;
      }
      plume_fuzz::check_step(env, action, before, env.step(action));
    }
    if (env.done()) {
      bool refused = false;
      try {
        env.step(0);
      } catch (const std::logic_error&) {
        refused = true;
      }
      FUZZ_CHECK(refused);
    }
  }
}

void fuzz_vec_env(const plume::EnvConfig& config, FuzzedDataProvider& in) {
  const int n = in.ConsumeIntegralInRange(1, 4);
  plume::VecEnv envs(config, n, in.ConsumeIntegralInRange<std::uint64_t>(0, plume::kMaxStreamSeed),
                     static_cast<plume::SeedStream>(in.ConsumeIntegralInRange(0, 2)));
  try {
    envs.reset();
  } catch (const std::runtime_error& e) {
    FUZZ_CHECK(config.wall_mode == plume::WallMode::kRandom);
    return;
  }
  std::vector<std::int64_t> actions(static_cast<std::size_t>(n));
  for (int t = 0; t < 300 && in.remaining_bytes() > 0; ++t) {
    bool bad = false;
    for (auto& a : actions) {
      a = in.ConsumeIntegralInRange<std::int64_t>(-1, plume::kNumActions);
      bad = bad || a < 0 || a >= plume::kNumActions;
    }
    std::vector<plume::Cell> before;
    for (int i = 0; i < n; ++i) before.push_back(envs.env(i).position());
    if (bad) {
      bool refused = false;
      try {
        envs.step(actions.data());
      } catch (const std::invalid_argument&) {
        refused = true;
      }
      FUZZ_CHECK(refused);
      for (int i = 0; i < n; ++i) FUZZ_CHECK(envs.env(i).position() == before[i]);  // nothing was played
      continue;
    }
    try {
      envs.step(actions.data());
    } catch (const std::runtime_error&) {
      FUZZ_CHECK(config.wall_mode == plume::WallMode::kRandom);  // an autoreset found no layout
      return;
    }
    for (int i = 0; i < n; ++i) {
      const bool ended = envs.terminated()[i] || envs.truncated()[i];
      FUZZ_CHECK(!(envs.success()[i] && !envs.terminated()[i]));
      FUZZ_CHECK(std::isfinite(envs.rewards()[i]));
      FUZZ_CHECK(envs.episode_steps()[i] >= 1 && envs.episode_steps()[i] <= config.episode_length);
      plume::Env& env = envs.env(i);
      if (ended)
        plume_fuzz::check_reset(env);  // autoreset: env i already plays its next episode
      else
        plume_fuzz::check_observation(env);
      const float* obs = envs.obs() + static_cast<std::ptrdiff_t>(i) * config.obs_size();
      for (int k = 0; k < config.obs_size(); ++k) FUZZ_CHECK(obs[k] == env.obs()[k]);
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  const plume::EnvConfig config = plume_fuzz::fuzzed_config(in, /*wide=*/false);
  if (!plume_fuzz::is_valid(config) || !plume_fuzz::cheap_to_play(config)) return 0;
  if (in.ConsumeBool())
    fuzz_env(config, in);
  else
    fuzz_vec_env(config, in);
  return 0;
}
