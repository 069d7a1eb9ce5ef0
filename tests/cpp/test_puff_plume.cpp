// The puff plume and the movie world: determinism per seed, transport by the wind, walls, the
// environment's readings from them, and every refusal of a bad field.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "plume/config.hpp"
#include "plume/env.hpp"
#include "plume/puff_plume.hpp"
#include "plume/vec_env.hpp"
#include "test_support.hpp"

namespace {

using plume::Cell;
using plume::EnvConfig;
using plume::PlumeKind;
using plume::PuffPlume;
using plume::WallMap;

EnvConfig puff_world() {
  EnvConfig c = EnvConfig::preset("no_walls");
  c.plume = PlumeKind::kPuff;
  return c;
}

// No meander, no diffusion, no growth: every puff rides the mean wind in a straight line.
EnvConfig still_puff_world() {
  EnvConfig c = puff_world();
  c.wind_meander_gain = 0.0;
  c.puff_diffusion = 0.0;
  c.puff_spread_rate = 0.0;
  c.puff_radius_m = 0.3;
  return c;
}

void expect_refused(const EnvConfig& c, const std::string& field) {
  try {
    c.validate();
    FAIL() << "validate() accepted a bad " << field;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("EnvConfig." + field), std::string::npos) << e.what();
  }
}

TEST(PuffPlume, TheSameSeedGrowsTheSamePlume) {
  const EnvConfig c = puff_world();
  const WallMap walls = WallMap::Zero(c.height, c.width);
  PuffPlume a(c), b(c), other(c);
  a.reset(&walls, false, {5, 2}, 0.3, 42);
  b.reset(&walls, false, {5, 2}, 0.3, 42);
  other.reset(&walls, false, {5, 2}, 0.3, 43);
  for (int step = 0; step < 20; ++step) {
    EXPECT_EQ(a.puffs(), b.puffs());
    EXPECT_TRUE((a.concentration_field() == b.concentration_field()).all());
    a.advance_step();
    b.advance_step();
    other.advance_step();
  }
  EXPECT_FALSE((a.concentration_field() == other.concentration_field()).all());
  EXPECT_GT(a.puffs(), 0);
}

TEST(PuffPlume, AStillWindCarriesPuffsStraightDownwind) {
  const EnvConfig c = still_puff_world();
  const WallMap walls = WallMap::Zero(c.height, c.width);
  PuffPlume plume(c);
  plume.reset(&walls, false, {5, 2}, 0.0, 7);  // blowing east, along the row
  double axis = 0.0;
  for (int step = 0; step < 10; ++step) {
    for (int col = 3; col < c.width; ++col) axis += plume.concentration({5, col});
    // Upwind, and three rows off the axis (ten radii), nothing arrives.
    EXPECT_EQ(plume.concentration({5, 0}), 0.0);
    for (int col = 0; col < c.width; ++col) EXPECT_LT(plume.concentration({2, col}), 1e-12);
    EXPECT_DOUBLE_EQ(plume.wind_angle_at({0, 9}), 0.0);
    plume.advance_step();
  }
  EXPECT_GT(axis, 1.0);
}

TEST(PuffPlume, AWallCastsAShadowAndStopsPuffs) {
  const EnvConfig c = still_puff_world();
  WallMap walls = WallMap::Zero(c.height, c.width);
  for (int row = 3; row <= 7; ++row) walls(row, 5) = 1;  // across the wind, downwind of the source
  PuffPlume plume(c);
  plume.reset(&walls, true, {5, 2}, 0.0, 7);
  double before = 0.0;
  for (int step = 0; step < 10; ++step) {
    before += plume.concentration({5, 4});
    for (int col = 6; col < c.width; ++col) EXPECT_EQ(plume.concentration({5, col}), 0.0);
    EXPECT_EQ(plume.concentration_field()(5, 5), 0.0);
    plume.advance_step();
  }
  EXPECT_GT(before, 1.0);  // the puffs pile up against the wall
}

TEST(PuffPlume, ReadingsAreIntermittentDownwind) {
  // Default meander and diffusion: a few metres downwind the sensor reads bursts and zeros.
  EnvConfig c = puff_world();
  c.episode_length = 400;
  c.start_mode = plume::StartMode::kFixed;
  c.source_mode = plume::SourceMode::kFixed;
  c.start_row = 5;
  c.start_col = 6;
  c.source_row = 5;
  c.source_col = 2;
  plume::Env env(c);
  int zeros = 0, readings = 0, positives = 0, downwind = 0;
  for (std::uint64_t seed = 0; downwind < 10; ++seed) {
    env.reset(seed);
    if (std::cos(env.wind_angle()) < std::cos(0.5)) continue;  // the sensor sits 4 m east of the source
    ++downwind;
    // Keep the robot still by bumping between two cells: it reads at (5, 6) on every other step.
    for (int step = 0; step < 40 && !env.done(); ++step) {
      env.step(step % 2 == 0 ? 3 : 2);
      if (env.position() == Cell{5, 6}) {
        ++readings;
        zeros += env.last_reading() == 0;
        positives += env.last_reading() > 0;
      }
    }
  }
  EXPECT_EQ(readings, 200);
  EXPECT_GT(zeros, readings / 10);
  EXPECT_GT(positives, readings / 10);
}

TEST(PuffPlume, EnvAndVecEnvPlayTheSameEpisodes) {
  const EnvConfig c = puff_world();
  plume::VecEnv vec(c, 3, 11, plume::SeedStream::kTest);
  vec.reset();
  std::vector<std::unique_ptr<plume::Env>> envs;
  for (int i = 0; i < 3; ++i) {
    envs.push_back(std::make_unique<plume::Env>(c));
    envs.back()->reset(vec.episode_seed_of(i, 0));
  }
  plume::Rng moves(3);
  std::vector<bool> playing(3, true);
  for (int step = 0; step < 30; ++step) {
    std::vector<std::int32_t> actions(3);
    for (int i = 0; i < 3; ++i) actions[i] = static_cast<std::int32_t>(moves.below(4));
    vec.step(actions.data());
    for (int i = 0; i < 3; ++i) {
      if (!playing[i]) continue;
      envs[i]->step(actions[i]);
      if (envs[i]->done()) {  // the VecEnv has moved on to its next episode
        playing[i] = false;
        continue;
      }
      EXPECT_EQ(envs[i]->last_reading(), vec.env(i).last_reading());
      EXPECT_EQ(envs[i]->measured_wind_angle(), vec.env(i).measured_wind_angle());
    }
  }
}

TEST(PuffPlume, TheWindChannelShowsTheLocalWind) {
  EnvConfig c = puff_world();
  plume::Env env(c);
  env.reset(5);
  const double measured = env.measured_wind_angle();
  EXPECT_DOUBLE_EQ(measured, env.puff_plume().wind_angle_at(env.position()));
  const float turns = plume_test::obs_at(env.obs(), c, plume::kWind, env.position().row, env.position().col);
  EXPECT_NEAR(turns, measured / plume_test::kTwoPi, 1e-6);
}

TEST(PuffPlume, BadFieldsAreRefusedByName) {
  EnvConfig c = puff_world();
  c.puff_amount = std::nan("");
  expect_refused(c, "puff_amount");
  c = puff_world();
  c.puff_radius_m = 0.0;
  expect_refused(c, "puff_radius_m");
  c = puff_world();
  c.puff_amount = 1e6;
  expect_refused(c, "puff_amount");  // a puff's peak beyond the readings' contract
  c = puff_world();
  c.wind_speed_mps = -1.0;
  expect_refused(c, "wind_speed_mps");
  c = puff_world();
  c.wind_speed_mps = 5.0;  // five cells a step in five sub-steps is more than a cell per sub-step
  expect_refused(c, "puff_substeps");
  c = puff_world();
  c.wind_diffusivity = 100.0;
  expect_refused(c, "wind_diffusivity");
  c = puff_world();
  c.wind_meander_gain = 1e-6;  // a meander too fast for its sub-step diverges, however small
  c.wind_meander_bandwidth = 1000.0;
  expect_refused(c, "wind_meander_bandwidth");
  c = puff_world();
  c.wind_drift_deg = 2.0;
  expect_refused(c, "wind_drift_deg");
  c = puff_world();
  c.step_s = 0.0;
  expect_refused(c, "step_s");
  c = puff_world();
  c.puff_substeps = 0;
  expect_refused(c, "puff_substeps");
  c = puff_world();
  c.wind_meander_damping = std::numeric_limits<double>::infinity();
  expect_refused(c, "wind_meander_damping");
}

std::shared_ptr<const plume::Movie> ramp_movie(int frames, int height, int width) {
  std::vector<double> concentration(static_cast<std::size_t>(frames * height * width));
  for (std::size_t i = 0; i < concentration.size(); ++i) concentration[i] = static_cast<double>(i / (height * width));
  return std::make_shared<plume::Movie>(frames, height, width, concentration, std::vector<double>(frames, 1.0));
}

EnvConfig movie_world(int frames) {
  EnvConfig c = EnvConfig::preset("no_walls");
  c.plume = PlumeKind::kMovie;
  c.source_mode = plume::SourceMode::kFixed;
  c.source_row = 2;
  c.source_col = 2;
  c.episode_length = 20;
  c.movie = ramp_movie(frames, c.height, c.width);
  return c;
}

TEST(MovieWorld, EachStepReadsTheNextFrame) {
  const EnvConfig c = movie_world(60);
  plume::Env env(c);
  std::vector<int> starts;
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    env.reset(seed);
    const int first = env.movie_frame();
    starts.push_back(first);
    EXPECT_GE(first, 0);
    EXPECT_LE(first, 60 - c.episode_length - 1);
    EXPECT_DOUBLE_EQ(env.expected_reading(env.position()), first);  // the ramp's value is its frame
    EXPECT_DOUBLE_EQ(env.measured_wind_angle(), 1.0);
    for (int step = 1; step <= 3 && !env.done(); ++step) {
      env.step(step % 2 == 0 ? 2 : 3);
      if (!env.done()) {
        EXPECT_EQ(env.movie_frame(), first + step);
      }
    }
  }
  EXPECT_NE(starts.front(), starts.back());  // the seed picks the start frame
}

TEST(MovieWorld, BadMoviesAreRefused) {
  EnvConfig c = movie_world(60);
  c.movie = nullptr;
  expect_refused(c, "movie");
  c = movie_world(20);  // an episode of 20 steps needs 21 frames
  expect_refused(c, "movie");
  c = movie_world(60);
  c.movie = ramp_movie(60, 8, 10);
  expect_refused(c, "movie");
  c = movie_world(60);
  c.source_mode = plume::SourceMode::kRandom;
  expect_refused(c, "source_mode");
  std::vector<double> bad(2 * 9, 0.5);
  bad[7] = -1.0;
  EXPECT_THROW(plume::Movie(2, 3, 3, bad, {0.0, 0.0}), std::invalid_argument);
  bad[7] = std::nan("");
  EXPECT_THROW(plume::Movie(2, 3, 3, bad, {0.0, 0.0}), std::invalid_argument);
  bad[7] = 0.5;
  EXPECT_THROW(plume::Movie(2, 3, 3, bad, {0.0}), std::invalid_argument);  // one wind angle for two frames
  EXPECT_THROW(plume::Movie(2, 3, 3, {0.5}, {0.0, 0.0}), std::invalid_argument);
}

}  // namespace
