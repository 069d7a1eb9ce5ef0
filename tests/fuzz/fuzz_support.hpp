// Shared parts of the libFuzzer targets: configurations built from the fuzzer's bytes, and the
// invariants every target checks on every step. A broken invariant aborts with its message, which
// libFuzzer reports as a crash with the input that caused it.
#pragma once

#include <fuzzer/FuzzedDataProvider.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>

#include "plume/config.hpp"
#include "plume/env.hpp"
#include "plume/grid.hpp"
#include "plume/puff_plume.hpp"

namespace plume_fuzz {

[[noreturn]] inline void fail(const char* what, const char* file, int line) {
  std::fprintf(stderr, "invariant broken at %s:%d: %s\n", file, line, what);
  std::abort();
}
#define FUZZ_CHECK(condition)                                             \
  do {                                                                    \
    if (!(condition)) ::plume_fuzz::fail(#condition, __FILE__, __LINE__); \
  } while (0)

// Any double, weighted towards the edges of every range: ordinary values, any bit pattern, and
// the extremes (the largest finite double, infinities, NaN, denormals).
inline double any_double(FuzzedDataProvider& in) {
  switch (in.ConsumeIntegralInRange(0, 3)) {
    case 0:
      return in.ConsumeFloatingPointInRange(0.0, 10.0);
    case 1:
      return in.ConsumeFloatingPoint<double>();
    case 2: {
      constexpr double kSpecial[] = {0.0,
                                     -0.0,
                                     1.0,
                                     -1.0,
                                     std::numeric_limits<double>::max(),
                                     -std::numeric_limits<double>::max(),
                                     std::numeric_limits<double>::infinity(),
                                     -std::numeric_limits<double>::infinity(),
                                     std::numeric_limits<double>::quiet_NaN(),
                                     std::numeric_limits<double>::min(),
                                     std::numeric_limits<double>::denorm_min(),
                                     1e-300,
                                     1e300};
      return kSpecial[in.ConsumeIntegralInRange<std::size_t>(0, std::size(kSpecial) - 1)];
    }
    default:
      return in.ConsumeFloatingPointInRange(-1e6, 1e6);
  }
}

// Any int, weighted towards `lo..hi` (the useful range) with the whole int range reachable.
inline int any_int(FuzzedDataProvider& in, int lo, int hi) {
  switch (in.ConsumeIntegralInRange(0, 2)) {
    case 0:
      return in.ConsumeIntegralInRange(lo, hi);
    case 1:
      return in.ConsumeIntegral<int>();
    default:
      return in.ConsumeBool() ? std::numeric_limits<int>::max() : std::numeric_limits<int>::min();
  }
}

// Every EnvConfig field from the bytes. wide: each over its whole type (most configs are then
// invalid); otherwise within the ranges where episodes run, on grids of up to `max_side` cells.
inline plume::EnvConfig fuzzed_config(FuzzedDataProvider& in, bool wide, int max_side = 12) {
  using plume::EnvConfig;
  EnvConfig c = EnvConfig::preset(EnvConfig::preset_names()[in.ConsumeIntegralInRange<std::size_t>(0, 2)]);
  auto integer = [&](int lo, int hi) { return wide ? any_int(in, lo, hi) : in.ConsumeIntegralInRange(lo, hi); };
  // Ranges that follow an earlier field use its value clamped to where it is useful, so that a
  // wide (any int) field never makes an empty range or an overflow here.
  auto useful = [](int value, int lo, int hi) { return std::clamp(value, lo, hi); };
  auto real = [&](double lo, double hi) { return wide ? any_double(in) : in.ConsumeFloatingPointInRange(lo, hi); };
  c.height = integer(plume::kMinGridSize, max_side);
  c.width = integer(plume::kMinGridSize, max_side);
  c.episode_length = integer(1, 120);
  c.a_w = real(0.0, 3.0);
  c.a_d = real(0.0, 2.0);
  c.a_c = real(1e-4, 1.0);
  c.a_r = real(0.05, 5.0);
  c.a_s = real(0.0, 50.0);
  c.wall_mode = static_cast<plume::WallMode>(in.ConsumeIntegralInRange(0, 2));
  c.wall_segments_min = integer(0, 3);
  c.wall_segments_max = integer(useful(c.wall_segments_min, 0, 3), 6);
  c.wall_length_min = integer(1, 3);
  c.wall_length_max = integer(useful(c.wall_length_min, 1, 3), 6);
  if (c.height > 0 && c.width > 0 && c.height <= plume::kMaxGridSize && c.width <= plume::kMaxGridSize) {
    c.fixed_walls = plume::WallMap::Zero(c.height, c.width);
    for (int i = 0; i < c.cells(); ++i)
      c.fixed_walls.data()[i] = in.ConsumeIntegralInRange(0, 3) == 0 ? (wide && in.ConsumeBool() ? 2 : 1) : 0;
  }
  c.start_mode = static_cast<plume::StartMode>(in.ConsumeIntegralInRange(0, 1));
  const int rows = useful(c.height, 1, max_side), cols = useful(c.width, 1, max_side);
  c.start_row = integer(0, rows - 1);
  c.start_col = integer(0, cols - 1);
  c.source_mode = static_cast<plume::SourceMode>(in.ConsumeIntegralInRange(0, 1));
  c.source_row = integer(0, rows - 1);
  c.source_col = integer(0, cols - 1);
  c.trajectory = static_cast<plume::TrajectoryEncoding>(in.ConsumeIntegralInRange(0, 1));
  c.success_distance = integer(0, 2);
  const int success = useful(c.success_distance, 0, 2);
  c.min_start_distance = integer(success + 1, success + 4);
  c.reward_success = real(-50.0, 50.0);
  c.reward_failure = real(-50.0, 50.0);
  c.reward_step = real(-5.0, 5.0);
  if (in.ConsumeBool()) {  // the world apart from the model, half the time
    c.wind_offset_deg = real(-180.0, 180.0);
    c.wind_noise_deg = real(0.0, 45.0);
    c.wind_drift_deg = real(0.0, 20.0);
    c.sensor_background = real(0.0, 2.0);
    c.sensor_gain = real(0.0, 3.0);
    c.sensor_dropout = real(0.0, 1.0);
  }
  c.observation = static_cast<plume::Observation>(in.ConsumeIntegralInRange(0, 2));
  // Last, so that the corpus's earlier bytes keep the fields they always set. Connected walls
  // only on the small grids: on a wide config's grid of up to 128 x 128 with thousands of
  // segments, each of reset()'s 10,000 layout attempts would flood-fill it twice.
  if (in.ConsumeBool()) c.cell_m = real(0.05, 4.0);
  c.free_connected = !wide && in.ConsumeBool();
  if (in.ConsumeBool()) {  // a puff plume, a third of the time; its fields last, as above
    c.plume = in.ConsumeIntegralInRange(0, 2) == 0 ? plume::PlumeKind::kPuff : plume::PlumeKind::kModel;
    c.step_s = real(0.1, 2.0);
    c.puff_substeps = integer(1, 40);
    c.wind_speed_mps = real(0.3, 2.0);
    c.wind_node_m = real(0.5, 4.0);
    c.wind_diffusivity = real(0.0, 2.0);
    c.wind_meander_gain = real(0.0, 1.0);
    c.wind_meander_damping = real(0.05, 1.0);
    c.wind_meander_bandwidth = real(0.05, 1.0);
    c.puff_release_rate = real(0.5, 10.0);
    c.puff_amount = real(0.01, 2.0);
    c.puff_radius_m = real(0.1, 1.0);
    c.puff_spread_rate = real(0.0, 0.5);
    c.puff_diffusion = real(0.0, 1.0);
  }
  return c;
}

// The warm-up and the steps of a puff world cost what its grid, wind and sub-steps make them: the
// targets play an episode of one only where a reset stays cheap.
inline bool cheap_to_play(const plume::EnvConfig& c) {
  if (c.plume != plume::PlumeKind::kPuff) return true;
  return std::ceil(plume::puff_warmup_s(c) / c.step_s) * c.puff_substeps <= 150.0;
}

// validate() either accepts the config or throws std::invalid_argument naming the field.
inline bool is_valid(const plume::EnvConfig& c) {
  try {
    c.validate();
    return true;
  } catch (const std::invalid_argument& e) {
    FUZZ_CHECK(std::string(e.what()).rfind("EnvConfig.", 0) == 0);
    return false;
  }
}

// reset() draws an episode, or (for settings that leave too few valid layouts, which validation
// cannot foresee for random walls) says it could not.
inline bool reset_or_give_up(plume::Env& env, std::uint64_t seed) {
  try {
    env.reset(seed);
    return true;
  } catch (const std::runtime_error& e) {
    FUZZ_CHECK(env.config().wall_mode == plume::WallMode::kRandom);
    FUZZ_CHECK(std::string(e.what()).rfind("could not draw a valid episode", 0) == 0);
    return false;
  }
}

// The largest expected reading any cell can have: a_s (1 + 1 / a_r), or every puff at its peak.
inline double peak_reading(const plume::EnvConfig& c) {
  if (c.plume == plume::PlumeKind::kPuff)
    return plume::kMaxPuffs * c.puff_amount / (std::pow(2.0 * 3.141592653589793, 1.5) * std::pow(c.puff_radius_m, 3));
  return c.a_s * (1.0 + 1.0 / c.a_r);
}

// What every observation of a running or just-ended episode satisfies.
inline void check_observation(plume::Env& env) {
  const plume::EnvConfig& c = env.config();
  const plume::Cell here = env.position();
  FUZZ_CHECK(plume::is_free(env.walls(), here));  // the robot stands on a free cell
  FUZZ_CHECK(plume::is_free(env.walls(), env.source()));
  const float* obs = env.obs();
  for (int i = 0; i < c.obs_size(); ++i) FUZZ_CHECK(std::isfinite(obs[i]));
  const int cell = here.row * c.width + here.col;
  FUZZ_CHECK(env.last_reading() >= 0);  // a count: no wrap-around
  FUZZ_CHECK(obs[plume::kReading * c.cells() + cell] == static_cast<float>(env.last_reading()));
  const double lambda = env.expected_reading(here);
  FUZZ_CHECK(std::isfinite(lambda) && lambda >= 0.0 && lambda <= peak_reading(c) * (1.0 + 1e-12));
  for (int i = 0; i < c.cells(); ++i) FUZZ_CHECK(obs[plume::kWalls * c.cells() + i] == (env.walls().data()[i] ? 1.0f : 0.0f));
  if (c.observes_belief()) {  // a distribution over the free cells
    double total = 0.0;
    for (int i = 0; i < c.cells(); ++i) {
      const float p = obs[plume::kBelief * c.cells() + i];
      FUZZ_CHECK(p >= 0.0f && p <= 1.0f);
      FUZZ_CHECK(p == 0.0f || !env.walls().data()[i]);
      total += p;
    }
    FUZZ_CHECK(std::fabs(total - 1.0) < 1e-3);
  }
  if (c.observation == plume::Observation::kBeliefDistance) {  // a mean walk, or cells() where no walk exists
    for (int i = 0; i < c.cells(); ++i) {
      const float d = obs[plume::kExpectedDistance * c.cells() + i];
      FUZZ_CHECK(d >= 0.0f && d <= static_cast<float>(c.cells()));
      FUZZ_CHECK(!env.walls().data()[i] || d == static_cast<float>(c.cells()));
    }
  }
}

// One step's result against the rules: success next to the source, a crash into a wall or off
// the grid that leaves the robot where it was, a timeout after episode_length steps.
inline void check_step(plume::Env& env, int action, plume::Cell before, const plume::StepResult& r) {
  const plume::EnvConfig& c = env.config();
  const plume::Cell target = plume::moved(before, action);
  const bool blocked = !plume::is_free(env.walls(), target);
  FUZZ_CHECK(env.steps() >= 1 && env.steps() <= c.episode_length);
  if (blocked) {
    FUZZ_CHECK(r.terminated && !r.success && !r.truncated && env.position() == before);
    FUZZ_CHECK(static_cast<double>(r.reward) == static_cast<double>(static_cast<float>(c.reward_failure)));
    return;
  }
  FUZZ_CHECK(env.position() == target);
  const bool found = plume::manhattan(target, env.source()) <= c.success_distance;
  FUZZ_CHECK(r.success == found && r.terminated == found);
  FUZZ_CHECK(r.truncated == (!found && env.steps() == c.episode_length));
  FUZZ_CHECK(env.done() == (r.terminated || r.truncated));
  check_observation(env);
}

// The episode's layout against the config's rules.
inline void check_reset(plume::Env& env) {
  const plume::EnvConfig& c = env.config();
  FUZZ_CHECK(env.steps() == 0 && !env.done());
  FUZZ_CHECK(plume::manhattan(env.start(), env.source()) >= c.min_start_distance);
  if (c.start_mode == plume::StartMode::kFixed) FUZZ_CHECK(env.start() == (plume::Cell{c.start_row, c.start_col}));
  if (c.source_mode == plume::SourceMode::kFixed) FUZZ_CHECK(env.source() == (plume::Cell{c.source_row, c.source_col}));
  check_observation(env);
}

}  // namespace plume_fuzz
