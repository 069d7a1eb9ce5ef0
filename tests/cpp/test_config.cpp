// EnvConfig: presets and validation (std::invalid_argument naming the field and the value).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "plume/config.hpp"
#include "plume/env.hpp"
#include "plume/vec_env.hpp"
#include "test_support.hpp"

namespace {

using plume::EnvConfig;
using plume::SourceMode;
using plume::StartMode;
using plume::WallMap;
using plume::WallMode;

// Expects validate() to throw std::invalid_argument whose message contains every piece.
void expect_invalid(const EnvConfig& c, std::initializer_list<std::string> pieces) {
  try {
    c.validate();
    ADD_FAILURE() << "validate() accepted the config; expected a message with '" << *pieces.begin() << "'";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    for (const std::string& piece : pieces)
      EXPECT_NE(what.find(piece), std::string::npos) << "'" << what << "' lacks '" << piece << "'";
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type: " << e.what();
  }
  // Constructing an Env or a VecEnv with it throws the same way.
  EXPECT_THROW(plume::Env env(c), std::invalid_argument);
  EXPECT_THROW((plume::VecEnv(c, 2, 0)), std::invalid_argument);
}

TEST(EnvConfig, DefaultsAreValid) {
  EXPECT_NO_THROW(EnvConfig{}.validate());
  const EnvConfig c;
  EXPECT_EQ(c.height, 10);
  EXPECT_EQ(c.width, 10);
  EXPECT_EQ(c.episode_length, 100);
  EXPECT_EQ(c.reward_success, 20.0);
  EXPECT_EQ(c.reward_failure, -10.0);
  EXPECT_EQ(c.reward_step, -0.5);
  EXPECT_EQ(c.min_start_distance, 2);
  EXPECT_EQ(c.success_distance, 1);
  EXPECT_EQ(c.wall_segments_min, 1);
  EXPECT_EQ(c.wall_segments_max, 3);
  EXPECT_EQ(c.wall_length_min, 2);
  EXPECT_EQ(c.wall_length_max, 5);
  EXPECT_EQ(c.obs_size(), 4 * 10 * 10);
}

TEST(EnvConfig, Presets) {
  const EnvConfig all = EnvConfig::preset("all_random");
  EXPECT_EQ(all.wall_mode, WallMode::kRandom);
  EXPECT_EQ(all.start_mode, StartMode::kRandom);
  const EnvConfig none = EnvConfig::preset("no_walls");
  EXPECT_EQ(none.wall_mode, WallMode::kNone);
  EXPECT_EQ(none.start_mode, StartMode::kRandom);
  const EnvConfig fixed = EnvConfig::preset("fixed_start");
  EXPECT_EQ(fixed.wall_mode, WallMode::kNone);
  EXPECT_EQ(fixed.start_mode, StartMode::kFixed);
  EXPECT_EQ(fixed.start_row, 3);
  EXPECT_EQ(fixed.start_col, 3);
  const std::vector<std::string> paper = {"all_random", "no_walls", "fixed_start"};
  EXPECT_EQ(EnvConfig::paper_preset_names(), paper);
  const std::vector<std::string> names = {"all_random", "no_walls", "fixed_start", "room", "hall", "warehouse"};
  EXPECT_EQ(EnvConfig::preset_names(), names);
  for (const auto& name : names) EXPECT_NO_THROW(EnvConfig::preset(name).validate());
  for (const auto& name : paper) {
    EXPECT_EQ(EnvConfig::preset(name).cell_m, 1.0);
    EXPECT_FALSE(EnvConfig::preset(name).free_connected);
  }
}

// The site presets: the paper's rooms at a site's size, their metres the paper's metres.
TEST(EnvConfig, SitePresets) {
  const EnvConfig room = EnvConfig::preset("room");
  EXPECT_EQ(room.height, 20);
  EXPECT_EQ(room.width, 20);
  EXPECT_EQ(room.cell_m, 0.5);
  EXPECT_EQ(room.wall_mode, WallMode::kRandom);
  EXPECT_EQ(room.wall_segments_min, 1);  // the same 100 m^2: as many walls ...
  EXPECT_EQ(room.wall_segments_max, 3);
  EXPECT_EQ(room.wall_length_min, 4);  // ... of the same 2-5 m
  EXPECT_EQ(room.wall_length_max, 10);
  EXPECT_EQ(room.success_distance, 2);  // 1 m
  EXPECT_EQ(room.min_start_distance, 4);
  EXPECT_EQ(room.episode_length, 200);
  EXPECT_TRUE(room.free_connected);
  EXPECT_EQ(room.puff_substeps, 40);  // cells half as large: a quarter of the sub-step
  EnvConfig puff_room = room;
  puff_room.plume = plume::PlumeKind::kPuff;
  EXPECT_NO_THROW(puff_room.validate());  // 20 sub-steps would let a puff move 0.56 m in one
  const EnvConfig hall = EnvConfig::preset("hall");
  EXPECT_EQ(hall.height, 40);
  EXPECT_EQ(hall.cell_m, 1.0);
  EXPECT_EQ(hall.wall_mode, WallMode::kNone);
  EXPECT_EQ(hall.episode_length, 400);
  EXPECT_EQ(hall.success_distance, 1);
  EXPECT_EQ(hall.puff_substeps, 10);
  const EnvConfig warehouse = EnvConfig::preset("warehouse");
  EXPECT_EQ(warehouse.wall_segments_min, 16);  // 16 times the area
  EXPECT_EQ(warehouse.wall_segments_max, 48);
  EXPECT_EQ(warehouse.wall_length_min, 2);
  EXPECT_EQ(warehouse.wall_length_max, 5);
  // Non-square sites, and back: at_size of the paper's own size is the paper's world but for
  // the connectivity rule.
  const EnvConfig strip = EnvConfig::preset("all_random").at_size(16, 64, 1.0);
  EXPECT_EQ(strip.episode_length, 400);
  EXPECT_EQ(strip.wall_segments_min, 10);
  EXPECT_EQ(strip.wall_segments_max, 31);
  EnvConfig same = EnvConfig::preset("all_random").at_size(10, 10, 1.0);
  EXPECT_TRUE(same.free_connected);
  same.free_connected = false;
  EXPECT_EQ(same.wall_segments_max, 3);
  EXPECT_EQ(same.episode_length, 100);
}

TEST(EnvConfig, AtSizeRefusesBadSizesAndFixedWorlds) {
  const EnvConfig base = EnvConfig::preset("all_random");
  EXPECT_THROW(base.at_size(2, 10, 1.0), std::invalid_argument);
  EXPECT_THROW(base.at_size(10, plume::kMaxGridSize + 1, 1.0), std::invalid_argument);
  for (const double bad : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    try {
      base.at_size(20, 20, bad);
      ADD_FAILURE() << "no throw for cell_m " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("EnvConfig.cell_m"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(EnvConfig::preset("fixed_start").at_size(20, 20, 1.0), std::invalid_argument);
}

TEST(EnvConfig, CellSizeMustBeFinitePositive) {
  for (const double bad : {0.0, -0.5, 0.0009, 1000.5, 1e300, std::nan(""), std::numeric_limits<double>::infinity()}) {
    EnvConfig c;
    c.cell_m = bad;
    try {
      c.validate();
      ADD_FAILURE() << "no throw for cell_m " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("EnvConfig.cell_m must be a cell size in metres in 0.001..1000"), std::string::npos)
          << e.what();
    }
  }
}

TEST(EnvConfig, UnknownPresetThrows) {
  try {
    EnvConfig::preset("nope");
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("nope"), std::string::npos) << e.what();
  }
  EXPECT_THROW(EnvConfig::preset(""), std::invalid_argument);
  EXPECT_THROW(EnvConfig::preset("All_Random"), std::invalid_argument);
}

TEST(EnvConfig, GridSize) {
  EnvConfig c;
  c.height = 2;
  expect_invalid(c, {"height", "2"});
  c.height = 129;
  expect_invalid(c, {"height", "129"});
  c = EnvConfig{};
  c.width = 2;
  expect_invalid(c, {"width", "2"});
  c.width = 129;
  expect_invalid(c, {"width", "129"});
  c.width = -5;
  expect_invalid(c, {"width", "-5"});
  // The limits themselves are fine.
  for (int size : {3, 128}) {
    EnvConfig ok;
    ok.height = size;
    ok.width = size;
    EXPECT_NO_THROW(ok.validate()) << size;
  }
}

TEST(EnvConfig, EpisodeLength) {
  EnvConfig c;
  c.episode_length = 0;
  expect_invalid(c, {"episode_length", "0"});
  c.episode_length = -3;
  expect_invalid(c, {"episode_length", "-3"});
  c.episode_length = 1;
  EXPECT_NO_THROW(c.validate());
}

TEST(EnvConfig, DecayAndRandomWalkMustBePositiveAndFinite) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EnvConfig c;
  c.a_c = 0.0;
  expect_invalid(c, {"a_c", "0"});
  c.a_c = -0.25;
  expect_invalid(c, {"a_c", "-0.25"});
  c.a_c = nan;
  expect_invalid(c, {"a_c", "nan"});
  c.a_c = inf;
  expect_invalid(c, {"a_c", "inf"});
  c = EnvConfig{};
  c.a_r = 0.0;
  expect_invalid(c, {"a_r", "0"});
  c.a_r = -inf;
  expect_invalid(c, {"a_r", "inf"});
  c.a_r = nan;
  expect_invalid(c, {"a_r", "nan"});
}

TEST(EnvConfig, WidthDiffusionReleaseMustBeNonNegativeAndFinite) {
  for (const char* field : {"a_w", "a_d", "a_s"}) {
    EnvConfig c;
    double* value = std::string(field) == "a_w" ? &c.a_w : std::string(field) == "a_d" ? &c.a_d : &c.a_s;
    *value = -1.0;
    expect_invalid(c, {field, "-1"});
    *value = std::numeric_limits<double>::quiet_NaN();
    expect_invalid(c, {field, "nan"});
    *value = std::numeric_limits<double>::infinity();
    expect_invalid(c, {field, "inf"});
    *value = 0.0;  // zero is allowed
    EXPECT_NO_THROW(c.validate()) << field;
  }
}

TEST(EnvConfig, RewardsMustBeFinite) {
  EnvConfig c;
  c.reward_step = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(c, {"reward_step", "nan"});
}

TEST(EnvConfig, FixedStartOffTheGrid) {
  EnvConfig c = EnvConfig::preset("fixed_start");
  c.start_row = 10;
  expect_invalid(c, {"start_row", "10"});
  c.start_row = -1;
  expect_invalid(c, {"start_row", "-1"});
  c.start_row = 3;
  c.start_col = 12;
  expect_invalid(c, {"start_col", "12"});
  // Off-grid start values are ignored when the start is random.
  EnvConfig r;
  r.start_row = 99;
  EXPECT_NO_THROW(r.validate());
}

TEST(EnvConfig, FixedStartTooCloseToEveryCell) {
  // From (3,3) on 10 x 10 the farthest cell, (9,9), is 12 away: 13 can never be drawn.
  EnvConfig c = EnvConfig::preset("fixed_start");
  c.min_start_distance = 13;
  expect_invalid(c, {"min_start_distance", "13", "12"});
  c.min_start_distance = 12;
  EXPECT_NO_THROW(c.validate());
  plume::Env env(c);
  env.reset(4);
  EXPECT_EQ(env.source(), (plume::Cell{9, 9}));
  // The centre of 3 x 3 is at most 2 from any cell.
  EnvConfig d;
  d.height = d.width = 3;
  d.wall_mode = WallMode::kNone;
  d.start_mode = StartMode::kFixed;
  d.start_row = d.start_col = 1;
  d.min_start_distance = 3;
  expect_invalid(d, {"min_start_distance", "3"});
  d.start_row = 0;  // from a corner, 4
  EXPECT_NO_THROW(d.validate());
}

TEST(EnvConfig, FixedStartOnAFixedWall) {
  EnvConfig c;
  c.height = c.width = 5;
  c.wall_mode = WallMode::kFixed;
  c.fixed_walls = WallMap::Zero(5, 5);
  c.fixed_walls(1, 2) = 1;
  c.start_mode = StartMode::kFixed;
  c.start_row = 1;
  c.start_col = 2;
  expect_invalid(c, {"start_row", "(1, 2)"});
  c.start_col = 3;
  EXPECT_NO_THROW(c.validate());
}

TEST(EnvConfig, FixedSource) {
  EnvConfig c;
  c.height = c.width = 5;
  c.source_mode = SourceMode::kFixed;
  c.source_row = 5;
  expect_invalid(c, {"source_row", "0..4", "5"});
  c.source_row = 2;
  c.source_col = -1;
  expect_invalid(c, {"source_col", "-1"});
  c.source_col = 2;
  EXPECT_NO_THROW(c.validate());
  // The centre of 5 x 5 is at most 4 from any cell.
  c.min_start_distance = 5;
  expect_invalid(c, {"min_start_distance", "fixed source", "4"});
  c.min_start_distance = 2;
  // A fixed start next to it.
  c.start_mode = StartMode::kFixed;
  c.start_row = 2;
  c.start_col = 3;
  expect_invalid(c, {"source_row/source_col", "(2, 2)", "(2, 3)"});
  c.start_col = 4;
  EXPECT_NO_THROW(c.validate());
  // On a wall, or walled off from the fixed start.
  c.wall_mode = WallMode::kFixed;
  c.fixed_walls = WallMap::Zero(5, 5);
  c.fixed_walls(2, 2) = 1;
  expect_invalid(c, {"source_row/source_col", "(2, 2)", "wall"});
  c.fixed_walls = plume_test::walls_from({{0, 0, 0, 1, 0}, {0, 0, 0, 1, 0}, {0, 0, 0, 1, 0}, {0, 0, 0, 1, 0}, {0, 0, 0, 1, 0}});
  expect_invalid(c, {"source_row/source_col", "reachable"});
  // With a random start, some reachable cell must lie far enough from the source.
  c.start_mode = StartMode::kRandom;
  EXPECT_NO_THROW(c.validate());
  c.fixed_walls = plume_test::walls_from({{1, 1, 1, 1, 1}, {1, 1, 1, 1, 1}, {1, 0, 0, 1, 1}, {1, 1, 1, 1, 1}, {1, 1, 1, 1, 1}});
  c.source_col = 1;
  expect_invalid(c, {"fixed_walls", "fixed source"});
}

TEST(EnvConfig, FixedSourceIsWhereEveryEpisodeLeaks) {
  for (const WallMode walls : {WallMode::kNone, WallMode::kRandom}) {
    EnvConfig c;
    c.wall_mode = walls;
    c.source_mode = SourceMode::kFixed;
    c.source_row = 7;
    c.source_col = 1;
    plume::Env env(c);
    for (std::uint64_t seed = 0; seed < 200; ++seed) {
      env.reset(seed);
      ASSERT_EQ(env.source(), (plume::Cell{7, 1})) << "seed " << seed;
      ASSERT_GE(plume::manhattan(env.position(), env.source()), c.min_start_distance);
      ASSERT_EQ(env.walls()(7, 1), 0);
    }
  }
}

TEST(EnvConfig, FixedWallsOfTheWrongShape) {
  EnvConfig c;
  c.height = 5;
  c.width = 6;
  c.wall_mode = WallMode::kFixed;
  c.fixed_walls = WallMap::Zero(6, 5);  // transposed
  expect_invalid(c, {"fixed_walls", "6 x 5"});
  c.fixed_walls = WallMap();  // empty
  expect_invalid(c, {"fixed_walls", "0 x 0"});
  c.fixed_walls = WallMap::Zero(5, 6);
  EXPECT_NO_THROW(c.validate());
  c.fixed_walls(0, 0) = 2;  // not a 0/1 map
  expect_invalid(c, {"fixed_walls"});
  // The shape is irrelevant unless the walls are fixed.
  c.wall_mode = WallMode::kRandom;
  c.fixed_walls = WallMap::Zero(2, 2);
  EXPECT_NO_THROW(c.validate());
}

TEST(EnvConfig, FixedWallMapWithNoValidPair) {
  // Every free cell is isolated: no two connected free cells at distance >= 2.
  EnvConfig c;
  c.height = c.width = 3;
  c.wall_mode = WallMode::kFixed;
  c.fixed_walls = plume_test::walls_from({{0, 1, 0}, {1, 0, 1}, {0, 1, 0}});
  expect_invalid(c, {"fixed_walls"});
  // Free cells in pairs of adjacent cells only: still distance 1 at most.
  c.fixed_walls = plume_test::walls_from({{0, 0, 1}, {1, 1, 1}, {0, 0, 1}});
  expect_invalid(c, {"fixed_walls"});
  // Three in a row are enough (distance 2).
  c.fixed_walls = plume_test::walls_from({{0, 0, 0}, {1, 1, 1}, {1, 1, 1}});
  EXPECT_NO_THROW(c.validate());
  // The fixed start enclosed by walls: nothing reachable at distance >= 2.
  c.fixed_walls = plume_test::walls_from({{0, 1, 0}, {1, 0, 1}, {0, 1, 0}});
  c.fixed_walls(0, 0) = 0;
  c.start_mode = StartMode::kFixed;
  c.start_row = 1;
  c.start_col = 1;
  expect_invalid(c, {"fixed_walls"});
  // Start with one free neighbour only, distance 1: still invalid.
  c.fixed_walls = plume_test::walls_from({{1, 1, 1}, {1, 0, 0}, {1, 1, 1}});
  expect_invalid(c, {"fixed_walls"});
  c.fixed_walls(2, 2) = 0;  // (1,1)->(1,2)->(2,2): distance 2
  EXPECT_NO_THROW(c.validate());
}

TEST(EnvConfig, DistancesAndWallSegments) {
  EnvConfig c;
  c.min_start_distance = 1;  // must exceed success_distance = 1
  expect_invalid(c, {"min_start_distance", "1"});
  c.min_start_distance = 19;  // 10 + 10 - 2 = 18 at most
  expect_invalid(c, {"min_start_distance", "19"});
  c = EnvConfig{};
  c.success_distance = -1;
  expect_invalid(c, {"success_distance", "-1"});
  c = EnvConfig{};
  c.wall_segments_min = -1;
  expect_invalid(c, {"wall_segments_min", "-1"});
  c = EnvConfig{};
  c.wall_segments_max = 0;
  expect_invalid(c, {"wall_segments_max", "0"});
  c = EnvConfig{};
  c.wall_length_min = 0;
  expect_invalid(c, {"wall_length_min", "0"});
  c.wall_length_min = 11;
  expect_invalid(c, {"wall_length_min", "11"});
  c = EnvConfig{};
  c.wall_length_max = 1;
  expect_invalid(c, {"wall_length_max", "1"});
}

TEST(VecEnvConfig, NumEnvsMustBePositive) {
  for (int n : {0, -1}) {
    try {
      plume::VecEnv venv(EnvConfig{}, n, 0);
      ADD_FAILURE() << "no throw for num_envs " << n;
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("num_envs"), std::string::npos) << what;
      EXPECT_NE(what.find(std::to_string(n)), std::string::npos) << what;
    }
  }
}

TEST(VecEnvConfig, StreamSeedRange) {
  EXPECT_THROW((plume::VecEnv(EnvConfig{}, 1, plume::kMaxStreamSeed + 1, plume::SeedStream::kTest)), std::invalid_argument);
  EXPECT_THROW((plume::VecEnv(EnvConfig{}, 1, plume::kMaxStreamSeed + 1, plume::SeedStream::kValidation)), std::invalid_argument);
  EXPECT_NO_THROW((plume::VecEnv(EnvConfig{}, 1, plume::kMaxStreamSeed, plume::SeedStream::kTest)));
  // Any 64-bit seed is fine on the training stream.
  EXPECT_NO_THROW((plume::VecEnv(EnvConfig{}, 1, ~0ULL, plume::SeedStream::kTrain)));
}

}  // namespace

namespace {

TEST(EnvConfig, PeakExpectedReadingIsBounded) {
  EnvConfig c;
  c.a_s = std::numeric_limits<double>::max();
  expect_invalid(c, {"a_s", "peak expected reading"});
  c.a_r = 1.0;
  c.a_s = plume::kMaxExpectedReading / 2;  // peak exactly at the bound
  EXPECT_NO_THROW(c.validate());
  c.a_r = 0.5;  // the same release rate, a sharper molecular term: 1.5e6
  expect_invalid(c, {"a_s", "a_r = 0.5"});
  c.a_s = 1.0;
  c.a_r = 1e-300;  // 1 / a_r overflows the bound, not the arithmetic
  expect_invalid(c, {"a_s"});
}

TEST(EnvConfig, TheLongestEpisodeBuildsAndSteps) {
  EnvConfig c;
  c.episode_length = std::numeric_limits<int>::max();
  plume::Env env(c);
  env.reset(3);
  for (int i = 0; i < 5 && !env.done(); ++i) env.step(i % 2 == 0 ? 1 : 3);
  SUCCEED();
}

}  // namespace
