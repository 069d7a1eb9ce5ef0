// Env: the paper's Eq. 1 rewards and endings, observations, drawn layouts, lambda on drawn
// layouts, Eq. 8 readings, determinism.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "plume/env.hpp"
#include "plume/policies.hpp"
#include "test_support.hpp"

namespace {

using plume::Cell;
using plume::Env;
using plume::EnvConfig;
using plume::StartMode;
using plume::StepResult;
using plume::WallMap;
using plume::WallMode;
using plume_test::obs_at;

constexpr int kUp = 0, kDown = 1, kLeft = 2, kRight = 3;

std::vector<float> snapshot(const Env& env) { return std::vector<float>(env.obs(), env.obs() + env.config().obs_size()); }

// ---------------------------------------------------------------------------------------------
// Endings and rewards on a fixed 6 x 6 map, start fixed at (0,0):
//   S . . . . .
//   W . . . . .
//   . . . W . .
//   . . . . . .
//   . . . . . .
//   . . . . . .
EnvConfig corner_config(int episode_length = 100) {
  EnvConfig c;
  c.height = c.width = 6;
  c.episode_length = episode_length;
  c.wall_mode = WallMode::kFixed;
  c.fixed_walls = WallMap::Zero(6, 6);
  c.fixed_walls(1, 0) = 1;
  c.fixed_walls(2, 3) = 1;
  c.start_mode = StartMode::kFixed;
  c.start_row = 0;
  c.start_col = 0;
  return c;
}

std::uint64_t seed_with_source(const EnvConfig& c, Cell source) {
  const auto seeds = plume_test::find_seeds(c, 1, [&](const Env& e) { return e.source() == source; });
  if (seeds.empty()) ADD_FAILURE() << "no seed puts the source at (" << source.row << ", " << source.col << ")";
  return seeds.empty() ? 0 : seeds[0];
}

void expect_crash(int action) {
  const EnvConfig c = corner_config();
  Env env(c);
  env.reset(seed_with_source(c, {4, 4}));
  ASSERT_EQ(env.position(), (Cell{0, 0}));
  ASSERT_TRUE(env.has_walls());
  const std::vector<float> before = snapshot(env);
  const int reading = env.last_reading();
  const StepResult r = env.step(action);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.reward, -10.0f);
  EXPECT_TRUE(env.done());
  EXPECT_EQ(env.position(), (Cell{0, 0}));
  EXPECT_EQ(snapshot(env), before);
  EXPECT_EQ(env.last_reading(), reading);
  EXPECT_THROW(env.step(kRight), std::logic_error);
}

TEST(EnvEndings, OffTheGridUp) { expect_crash(kUp); }
TEST(EnvEndings, OffTheGridLeft) { expect_crash(kLeft); }
TEST(EnvEndings, IntoAWall) { expect_crash(kDown); }

TEST(EnvEndings, OffTheGridOnEverySide) {
  // 3 x 3, no walls, fixed start in each corner: the two outward moves crash.
  for (const Cell corner : {Cell{0, 0}, Cell{0, 2}, Cell{2, 0}, Cell{2, 2}}) {
    EnvConfig c;
    c.height = c.width = 3;
    c.wall_mode = WallMode::kNone;
    c.start_mode = StartMode::kFixed;
    c.start_row = corner.row;
    c.start_col = corner.col;
    Env env(c);
    for (int a = 0; a < plume::kNumActions; ++a) {
      env.reset(1);
      const bool outward = plume::in_bounds(env.walls(), plume::moved(corner, a)) == false;
      const StepResult r = env.step(a);
      if (outward) {
        EXPECT_TRUE(r.terminated);
        EXPECT_EQ(r.reward, -10.0f);
        EXPECT_EQ(env.position(), corner);
      } else {
        EXPECT_FALSE(r.terminated && !r.success);  // a move inside: a step or a success
        EXPECT_EQ(env.position(), plume::moved(corner, a));
      }
    }
  }
}

TEST(EnvEndings, ReachingDistanceOneIsASuccess) {
  const EnvConfig c = corner_config();
  Env env(c);
  env.reset(seed_with_source(c, {0, 3}));
  ASSERT_EQ(env.source(), (Cell{0, 3}));
  StepResult r = env.step(kRight);  // (0,1): distance 2
  EXPECT_FALSE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.reward, -0.5f);
  EXPECT_FALSE(env.done());
  r = env.step(kRight);  // (0,2): distance 1
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_TRUE(r.success);
  EXPECT_EQ(r.reward, 20.0f);
  EXPECT_TRUE(env.done());
  EXPECT_EQ(env.position(), (Cell{0, 2}));
  EXPECT_EQ(env.steps(), 2);
  EXPECT_THROW(env.step(kRight), std::logic_error);
}

TEST(EnvEndings, SuccessFromBelowTheSource) {
  const EnvConfig c = corner_config();
  Env env(c);
  env.reset(seed_with_source(c, {3, 1}));
  EXPECT_EQ(env.step(kRight).reward, -0.5f);  // (0,1): distance 3
  EXPECT_EQ(env.step(kDown).reward, -0.5f);   // (1,1): distance 2
  const StepResult r = env.step(kDown);       // (2,1): distance 1
  EXPECT_TRUE(r.success);
  EXPECT_EQ(r.reward, 20.0f);
}

TEST(EnvEndings, DiagonalNeighbourIsNotASuccess) {
  // Manhattan, not Chebyshev: (1,2) is diagonal to the source (0,3), distance 2.
  const EnvConfig c = corner_config();
  Env env(c);
  env.reset(seed_with_source(c, {0, 3}));
  env.step(kRight);                // (0,1)
  StepResult r = env.step(kDown);  // (1,1): distance 3
  EXPECT_FALSE(r.terminated);
  r = env.step(kRight);  // (1,2): distance 2
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(r.reward, -0.5f);
  r = env.step(kRight);  // (1,3): distance 1
  EXPECT_TRUE(r.success);
}

TEST(EnvEndings, TruncatedAfterEpisodeLength) {
  const EnvConfig c = corner_config(5);
  Env env(c);
  env.reset(seed_with_source(c, {5, 5}));
  const int actions[] = {kRight, kLeft, kRight, kLeft};
  for (int a : actions) {
    const StepResult r = env.step(a);
    EXPECT_FALSE(r.terminated);
    EXPECT_FALSE(r.truncated);
    EXPECT_EQ(r.reward, -0.5f);
  }
  const StepResult r = env.step(kRight);  // the 5th step
  EXPECT_FALSE(r.terminated);
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.reward, -10.0f);
  EXPECT_TRUE(env.done());
  EXPECT_EQ(env.steps(), 5);
  EXPECT_EQ(env.position(), (Cell{0, 1}));  // the last move did happen
  EXPECT_THROW(env.step(kLeft), std::logic_error);
}

TEST(EnvEndings, SuccessOnTheLastStepIsASuccess) {
  const EnvConfig c = corner_config(2);
  Env env(c);
  env.reset(seed_with_source(c, {0, 3}));
  EXPECT_EQ(env.step(kRight).reward, -0.5f);
  const StepResult r = env.step(kRight);
  EXPECT_TRUE(r.terminated);
  EXPECT_TRUE(r.success);
  EXPECT_FALSE(r.truncated);
  EXPECT_EQ(r.reward, 20.0f);
}

TEST(EnvEndings, CrashOnTheLastStepIsTerminated) {
  const EnvConfig c = corner_config(1);
  Env env(c);
  env.reset(seed_with_source(c, {5, 5}));
  const StepResult r = env.step(kUp);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_EQ(r.reward, -10.0f);
}

TEST(EnvEndings, EpisodeLengthOneTruncatesTheFirstStep) {
  const EnvConfig c = corner_config(1);
  Env env(c);
  env.reset(seed_with_source(c, {5, 5}));
  const StepResult r = env.step(kRight);
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(r.reward, -10.0f);
}

TEST(EnvEndings, ConfiguredRewardsAndSuccessDistance) {
  EnvConfig c = corner_config();
  c.reward_step = -1.25;
  c.reward_success = 7.0;
  c.reward_failure = -3.5;
  c.success_distance = 0;  // must step onto the source
  Env env(c);
  env.reset(seed_with_source(c, {0, 3}));
  EXPECT_EQ(env.step(kRight).reward, -1.25f);
  EXPECT_EQ(env.step(kRight).reward, -1.25f);  // distance 1 is not enough now
  const StepResult r = env.step(kRight);
  EXPECT_TRUE(r.success);
  EXPECT_EQ(r.reward, 7.0f);
  env.reset(seed_with_source(c, {0, 3}));
  EXPECT_EQ(env.step(kUp).reward, -3.5f);
}

TEST(EnvEndings, InvalidActionsThrowAndChangeNothing) {
  const EnvConfig c = corner_config();
  Env env(c);
  env.reset(seed_with_source(c, {4, 4}));
  const std::vector<float> before = snapshot(env);
  for (int a : {4, -1, 100}) {
    try {
      env.step(a);
      ADD_FAILURE() << "no throw for action " << a;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(std::to_string(a)), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(env.steps(), 0);
  EXPECT_EQ(env.position(), (Cell{0, 0}));
  EXPECT_FALSE(env.done());
  EXPECT_EQ(snapshot(env), before);
  EXPECT_EQ(env.step(kRight).reward, -0.5f);  // still playable
}

TEST(EnvEndings, StepBeforeResetThrows) {
  Env env(EnvConfig{});
  EXPECT_FALSE(env.started());
  EXPECT_THROW(env.step(0), std::logic_error);
  EXPECT_THROW(env.expected_reading({0, 0}), std::logic_error);
  EXPECT_THROW(env.expected_reading_field(), std::logic_error);
}

TEST(EnvEndings, ResetAfterTheEndStartsAgain) {
  const EnvConfig c = corner_config();
  Env env(c);
  const std::uint64_t seed = seed_with_source(c, {4, 4});
  env.reset(seed);
  const std::vector<float> first = snapshot(env);
  env.step(kRight);
  env.step(kUp);  // crash
  ASSERT_TRUE(env.done());
  env.reset(seed);
  EXPECT_FALSE(env.done());
  EXPECT_EQ(env.steps(), 0);
  EXPECT_EQ(env.position(), (Cell{0, 0}));
  EXPECT_EQ(snapshot(env), first);
}

TEST(EnvEndings, RandomPlayRespectsTheRules) {
  // Whatever happens, each reward is one of the three and matches the flags and the geometry.
  Env env(EnvConfig::preset("all_random"));
  plume::Rng actions(42);
  int successes = 0, crashes = 0, truncations = 0;
  for (std::uint64_t episode = 0; episode < 300; ++episode) {
    env.reset(episode);
    for (;;) {
      const Cell before = env.position();
      const int a = static_cast<int>(actions.below(4));
      const Cell target = plume::moved(before, a);
      const StepResult r = env.step(a);
      ASSERT_NO_FATAL_FAILURE(plume_test::expect_obs_invariants(env, env.obs()));
      if (!plume::is_free(env.walls(), target)) {
        ASSERT_TRUE(r.terminated && !r.success && !r.truncated);
        ASSERT_EQ(r.reward, -10.0f);
        ASSERT_EQ(env.position(), before);
        ++crashes;
      } else if (plume::manhattan(target, env.source()) <= 1) {
        ASSERT_TRUE(r.terminated && r.success && !r.truncated);
        ASSERT_EQ(r.reward, 20.0f);
        ++successes;
      } else if (env.steps() == 100) {
        ASSERT_TRUE(r.truncated && !r.terminated && !r.success);
        ASSERT_EQ(r.reward, -10.0f);
        ++truncations;
      } else {
        ASSERT_FALSE(r.terminated || r.truncated || r.success);
        ASSERT_EQ(r.reward, -0.5f);
      }
      if (r.terminated || r.truncated) break;
    }
  }
  EXPECT_GT(successes, 10);
  EXPECT_GT(crashes, 100);
}

// ---------------------------------------------------------------------------------------------
// Observations

TEST(EnvObservation, StartCellObservedAtReset) {
  const EnvConfig c = EnvConfig::preset("fixed_start");
  Env env(c);
  for (std::uint64_t seed = 0; seed < 50; ++seed) {
    env.reset(seed);
    ASSERT_EQ(env.start(), (Cell{3, 3}));
    ASSERT_EQ(env.position(), (Cell{3, 3}));
    const float* o = env.obs();
    const float turns = static_cast<float>(env.wind_angle() / plume_test::kTwoPi);
    for (int r = 0; r < c.height; ++r)
      for (int col = 0; col < c.width; ++col) {
        const bool here = r == 3 && col == 3;
        ASSERT_EQ(obs_at(o, c, plume::kTrajectory, r, col), here ? 1.0f : 0.0f);
        ASSERT_EQ(obs_at(o, c, plume::kReading, r, col), here ? static_cast<float>(env.last_reading()) : 0.0f);
        ASSERT_EQ(obs_at(o, c, plume::kWind, r, col), here ? turns : 0.0f);
        ASSERT_EQ(obs_at(o, c, plume::kWalls, r, col), 0.0f);
      }
  }
}

TEST(EnvObservation, TrajectoryReadingsAndWindFollowTheRobot) {
  const EnvConfig c = EnvConfig::preset("fixed_start");
  // A loop that comes back to the start: (3,3) (3,4) (3,5) (4,5) (4,4) (4,3) (3,3) (2,3)
  const std::vector<int> path = {kRight, kRight, kDown, kLeft, kLeft, kUp, kUp};
  std::vector<Cell> cells = {{3, 3}};
  for (int a : path) cells.push_back(plume::moved(cells.back(), a));
  const auto seeds = plume_test::find_seeds(c, 20, [&](const Env& e) {
    for (const Cell x : cells)
      if (plume::manhattan(x, e.source()) <= 1) return false;
    return true;
  });
  ASSERT_EQ(seeds.size(), 20u);
  Env env(c);
  int nonzero_readings = 0;
  for (const std::uint64_t seed : seeds) {
    env.reset(seed);
    const float turns = static_cast<float>(env.wind_angle() / plume_test::kTwoPi);
    ASSERT_GE(turns, 0.0f);
    ASSERT_LT(turns, 1.0f);
    std::map<std::pair<int, int>, float> reading{{{3, 3}, static_cast<float>(env.last_reading())}};
    for (std::size_t k = 0; k <= path.size(); ++k) {
      if (k > 0) {
        const StepResult r = env.step(path[k - 1]);
        ASSERT_FALSE(r.terminated || r.truncated);
        ASSERT_EQ(env.position(), cells[k]);
        reading[{cells[k].row, cells[k].col}] = static_cast<float>(env.last_reading());
      }
      // The expected observation, built from the path so far.
      const float* o = env.obs();
      for (int r = 0; r < c.height; ++r)
        for (int col = 0; col < c.width; ++col) {
          const auto it = reading.find({r, col});
          const bool visited = it != reading.end();
          const bool here = cells[k] == Cell{r, col};
          ASSERT_EQ(obs_at(o, c, plume::kTrajectory, r, col), here      ? 1.0f
                                                              : visited ? 0.5f
                                                                        : 0.0f)
              << "step " << k << " cell " << r << "," << col;
          ASSERT_EQ(obs_at(o, c, plume::kReading, r, col), visited ? it->second : 0.0f);
          ASSERT_EQ(obs_at(o, c, plume::kWind, r, col), visited ? turns : 0.0f);
          ASSERT_EQ(obs_at(o, c, plume::kWalls, r, col), 0.0f);
          if (visited && it->second > 0) ++nonzero_readings;
        }
    }
  }
  EXPECT_GT(nonzero_readings, 0);  // the reading channel is actually exercised
}

TEST(EnvObservation, VisitCountsMarkTheCurrentCellNegative) {
  EnvConfig c = EnvConfig::preset("fixed_start");
  c.trajectory = plume::TrajectoryEncoding::kVisits;
  // (3,3) -> (3,4) -> (3,3) -> (3,4) -> (3,3): the start is visited three times, (3,4) twice.
  const std::vector<int> path = {kRight, kLeft, kRight, kLeft};
  const auto seeds = plume_test::find_seeds(c, 5, [&](const Env& e) {
    return plume::manhattan({3, 3}, e.source()) > 2 && plume::manhattan({3, 4}, e.source()) > 2;
  });
  ASSERT_EQ(seeds.size(), 5u);
  Env env(c);
  for (const std::uint64_t seed : seeds) {
    env.reset(seed);
    EXPECT_EQ(obs_at(env.obs(), c, plume::kTrajectory, 3, 3), -1.0f);
    const float expected_start[] = {1.0f, -2.0f, 2.0f, -3.0f};
    const float expected_right[] = {-1.0f, 1.0f, -2.0f, 2.0f};
    for (std::size_t k = 0; k < path.size(); ++k) {
      ASSERT_FALSE(env.step(path[k]).terminated);
      EXPECT_EQ(obs_at(env.obs(), c, plume::kTrajectory, 3, 3), expected_start[k]) << "step " << k + 1;
      EXPECT_EQ(obs_at(env.obs(), c, plume::kTrajectory, 3, 4), expected_right[k]) << "step " << k + 1;
    }
    env.reset(seed);  // counts start again
    EXPECT_EQ(obs_at(env.obs(), c, plume::kTrajectory, 3, 3), -1.0f);
    EXPECT_EQ(obs_at(env.obs(), c, plume::kTrajectory, 3, 4), 0.0f);
  }
}

TEST(EnvObservation, WallChannelAndInvariantsOnDrawnLayouts) {
  const EnvConfig c = EnvConfig::preset("all_random");
  Env env(c);
  for (std::uint64_t seed = 0; seed < 200; ++seed) {
    env.reset(seed);
    ASSERT_NO_FATAL_FAILURE(plume_test::expect_obs_invariants(env, env.obs()));
    for (int r = 0; r < c.height; ++r)
      for (int col = 0; col < c.width; ++col)
        ASSERT_EQ(obs_at(env.obs(), c, plume::kWalls, r, col), env.walls()(r, col) ? 1.0f : 0.0f);
  }
}

TEST(EnvObservation, ResetClearsThePreviousEpisode) {
  const EnvConfig c = EnvConfig::preset("all_random");
  Env played(c), fresh(c);
  played.reset(3);
  plume::Rng actions(1);
  while (!played.done()) played.step(static_cast<int>(actions.below(4)));
  played.reset(8);
  fresh.reset(8);
  EXPECT_EQ(snapshot(played), snapshot(fresh));
  EXPECT_EQ(played.walls().cast<int>().matrix(), fresh.walls().cast<int>().matrix());
  EXPECT_EQ(played.source(), fresh.source());
}

TEST(EnvObservation, CallerBufferIsWrittenInPlace) {
  const EnvConfig c = EnvConfig::preset("no_walls");
  std::vector<float> buffer(static_cast<std::size_t>(c.obs_size()) + 2, -7.0f);
  Env env(c, buffer.data() + 1);
  EXPECT_EQ(env.obs(), buffer.data() + 1);
  env.reset(5);
  Env owned(c);
  owned.reset(5);
  EXPECT_TRUE(std::equal(owned.obs(), owned.obs() + c.obs_size(), buffer.data() + 1));
  EXPECT_EQ(buffer.front(), -7.0f);  // nothing written outside
  EXPECT_EQ(buffer.back(), -7.0f);
}

// ---------------------------------------------------------------------------------------------
// Layouts over many seeds

TEST(EnvLayout, AllRandomRules) {
  const EnvConfig c = EnvConfig::preset("all_random");
  Env env(c);
  std::set<std::pair<int, int>> sources, starts;
  int min_walls = 1000, max_walls = 0;
  double angle_sum = 0;
  int quadrant[4] = {0, 0, 0, 0};
  const int n = 3000;
  for (std::uint64_t seed = 0; seed < static_cast<std::uint64_t>(n); ++seed) {
    env.reset(seed);
    const WallMap& w = env.walls();
    const Cell s = env.source(), st = env.start();
    ASSERT_EQ(w(s.row, s.col), 0);
    ASSERT_EQ(w(st.row, st.col), 0);
    ASSERT_GE(plume::manhattan(s, st), 2);
    ASSERT_EQ(env.position(), st);
    const std::vector<int> d = plume::bfs_distances(w, st);
    ASSERT_NE(d[static_cast<std::size_t>(s.row * c.width + s.col)], plume::kUnreachable) << "seed " << seed;
    const int wall_cells = (w != 0).count();
    ASSERT_GE(wall_cells, 2);
    ASSERT_LE(wall_cells, 15);
    ASSERT_TRUE(env.has_walls());
    ASSERT_TRUE((w <= 1).all());
    // Segments are at least 2 long: every wall cell has a wall 4-neighbour.
    for (int r = 0; r < c.height; ++r)
      for (int col = 0; col < c.width; ++col) {
        if (!w(r, col)) continue;
        bool neighbour = false;
        for (int a = 0; a < 4; ++a) {
          const Cell m = plume::moved({r, col}, a);
          neighbour = neighbour || (plume::in_bounds(w, m) && w(m.row, m.col));
        }
        ASSERT_TRUE(neighbour) << "isolated wall cell in seed " << seed;
      }
    ASSERT_GE(env.wind_angle(), 0.0);
    ASSERT_LT(env.wind_angle(), plume_test::kTwoPi);
    angle_sum += env.wind_angle();
    quadrant[static_cast<int>(env.wind_angle() / (plume_test::kTwoPi / 4))]++;
    min_walls = std::min(min_walls, wall_cells);
    max_walls = std::max(max_walls, wall_cells);
    sources.insert({s.row, s.col});
    starts.insert({st.row, st.col});
  }
  EXPECT_EQ(min_walls, 2);   // one segment of 2 happens
  EXPECT_GE(max_walls, 12);  // three long segments happen
  EXPECT_EQ(sources.size(), 100u);
  EXPECT_EQ(starts.size(), 100u);
  // Uniform angle: mean pi, standard error 2 pi / sqrt(12 n) = 0.033.
  EXPECT_NEAR(angle_sum / n, plume_test::kTwoPi / 2, 5 * 0.033);
  for (int q : quadrant) EXPECT_NEAR(q, n / 4, 5 * std::sqrt(n * 0.25 * 0.75));
}

TEST(EnvLayout, NoWallsPreset) {
  Env env(EnvConfig::preset("no_walls"));
  std::set<std::pair<int, int>> starts;
  for (std::uint64_t seed = 0; seed < 1000; ++seed) {
    env.reset(seed);
    ASSERT_FALSE(env.has_walls());
    ASSERT_FALSE((env.walls() != 0).any());
    ASSERT_GE(plume::manhattan(env.source(), env.start()), 2);
    starts.insert({env.start().row, env.start().col});
  }
  EXPECT_GT(starts.size(), 90u);  // the start is random
}

TEST(EnvLayout, FixedStartPreset) {
  Env env(EnvConfig::preset("fixed_start"));
  std::set<std::pair<int, int>> sources;
  for (std::uint64_t seed = 0; seed < 1000; ++seed) {
    env.reset(seed);
    ASSERT_EQ(env.start(), (Cell{3, 3}));
    ASSERT_FALSE(env.has_walls());
    ASSERT_GE(plume::manhattan(env.source(), env.start()), 2);
    sources.insert({env.source().row, env.source().col});
  }
  EXPECT_EQ(sources.size(), 100u - 5u);  // every cell but the start and its 4 neighbours
}

TEST(EnvLayout, ReachabilityRedrawsAcrossASplitMap) {
  // A full wall column splits the map: start and source must always share a side.
  EnvConfig c;
  c.height = 5;
  c.width = 6;
  c.wall_mode = WallMode::kFixed;
  c.fixed_walls = WallMap::Zero(5, 6);
  c.fixed_walls.col(2).setConstant(1);
  Env env(c);
  int left = 0, right = 0;
  for (std::uint64_t seed = 0; seed < 1000; ++seed) {
    env.reset(seed);
    const bool source_left = env.source().col < 2, start_left = env.start().col < 2;
    ASSERT_EQ(source_left, start_left) << "seed " << seed;
    ASSERT_NE(env.source().col, 2);
    (source_left ? left : right)++;
  }
  EXPECT_GT(left, 100);
  EXPECT_GT(right, 100);
}

TEST(EnvLayout, FixedStartWithRandomWallsNeverCoversTheStart) {
  EnvConfig c = EnvConfig::preset("all_random");
  c.start_mode = StartMode::kFixed;
  c.start_row = 4;
  c.start_col = 5;
  Env env(c);
  for (std::uint64_t seed = 0; seed < 1000; ++seed) {
    env.reset(seed);
    ASSERT_EQ(env.start(), (Cell{4, 5}));
    ASSERT_EQ(env.walls()(4, 5), 0);
    const std::vector<int> d = plume::bfs_distances(env.walls(), env.start());
    ASSERT_NE(d[static_cast<std::size_t>(env.source().row * c.width + env.source().col)], plume::kUnreachable);
  }
}

// Wall cells as a fraction of the grid, and whether every free cell is reachable from the start.
std::pair<double, bool> wall_fraction_and_connected(const Env& env) {
  const WallMap& walls = env.walls();
  const std::vector<int> d = plume::bfs_distances(walls, env.start());
  bool connected = true;
  for (int i = 0; i < static_cast<int>(walls.size()); ++i)
    if (walls.data()[i] == 0 && d[static_cast<std::size_t>(i)] == plume::kUnreachable) connected = false;
  return {static_cast<double>((walls != 0).count()) / static_cast<double>(walls.size()), connected};
}

// The site presets' random walls: as often as the paper's (metres of wall per square metre of
// floor, to the few per cent that overlaps change), and no free cell cut off, whereas the paper's
// own layouts leave pockets.
TEST(EnvLayout, SiteWallsAsOftenAsThePapersAndNeverCuttingACellOff) {
  const auto survey = [](const EnvConfig& c, int episodes) {
    Env env(c);
    double fraction = 0.0;
    int disconnected = 0;
    for (int seed = 0; seed < episodes; ++seed) {
      env.reset(static_cast<std::uint64_t>(seed));
      const auto [f, connected] = wall_fraction_and_connected(env);
      fraction += f / episodes;
      disconnected += connected ? 0 : 1;
    }
    return std::pair<double, int>{fraction / c.cell_m, disconnected};  // wall metres per square metre
  };
  const auto [paper_fraction, paper_pockets] = survey(EnvConfig::preset("all_random"), 2000);
  EXPECT_GT(paper_pockets, 0);
  for (const EnvConfig& site :
       {EnvConfig::preset("room"), EnvConfig::preset("warehouse"), EnvConfig::preset("all_random").at_size(80, 80, 1.0),
        EnvConfig::preset("all_random").at_size(16, 64, 1.0)}) {
    const auto [fraction, pockets] = survey(site, 200);
    EXPECT_EQ(pockets, 0) << site.height << " x " << site.width;
    EXPECT_GT(fraction, 0.85 * paper_fraction) << site.height << " x " << site.width;
    EXPECT_LT(fraction, 1.15 * paper_fraction) << site.height << " x " << site.width;
  }
}

TEST(EnvLayout, OtherGridSizes) {
  for (const auto& hw : std::vector<std::pair<int, int>>{{3, 3}, {3, 11}, {17, 4}, {128, 128}}) {
    EnvConfig c = EnvConfig::preset("all_random");
    c.height = hw.first;
    c.width = hw.second;
    c.wall_length_min = std::min(c.wall_length_min, std::min(c.height, c.width));
    Env env(c);
    for (std::uint64_t seed = 0; seed < (hw.first == 128 ? 3u : 200u); ++seed) {
      env.reset(seed);
      ASSERT_TRUE(plume::in_bounds(env.walls(), env.source()));
      ASSERT_EQ(env.walls().rows(), c.height);
      ASSERT_EQ(env.walls().cols(), c.width);
      ASSERT_EQ(env.walls()(env.source().row, env.source().col), 0);
      ASSERT_EQ(env.walls()(env.start().row, env.start().col), 0);
      ASSERT_GE(plume::manhattan(env.source(), env.start()), 2);
      ASSERT_NO_FATAL_FAILURE(plume_test::expect_obs_invariants(env, env.obs()));
      const plume::Field f = env.expected_reading_field();
      const plume::Field ref =
          plume_test::reference_lambda_field(plume::PlumeParams::from(c), env.walls(), env.source(), env.wind_angle());
      ASSERT_TRUE((f == ref).all()) << hw.first << "x" << hw.second << " seed " << seed;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Lambda on drawn layouts (A_b, A_o), compared with a recomputation from the public pieces.

TEST(EnvLambda, DrawnLayoutsMatchTheReference) {
  const EnvConfig c = EnvConfig::preset("all_random");
  const plume::PlumeParams p = plume::PlumeParams::from(c);
  Env env(c);
  int blocked_free = 0, around_edge = 0, blocked_no_edge = 0;
  for (std::uint64_t seed = 0; seed < 1500; ++seed) {
    env.reset(seed);
    const WallMap& w = env.walls();
    const Cell s = env.source();
    const plume::Field f = env.expected_reading_field();
    const plume::Field ref = plume_test::reference_lambda_field(p, w, s, env.wind_angle());
    const plume::WindFrame frame(env.wind_angle());
    for (int r = 0; r < c.height; ++r)
      for (int col = 0; col < c.width; ++col) {
        const Cell cell{r, col};
        ASSERT_EQ(f(r, col), ref(r, col)) << "seed " << seed << " cell " << r << "," << col;
        ASSERT_EQ(env.expected_reading(cell), f(r, col));
        if (w(r, col)) {
          ASSERT_EQ(f(r, col), 0.0);
          continue;
        }
        ASSERT_GT(f(r, col), 0.0);
        double x, y;
        frame.coordinates(s, cell, &x, &y);
        const double r_m = 1.0 / (c.a_r * (x * x + y * y + 1.0));
        const double r_x = (x >= 0 && x * x * c.a_c <= 1.0) ? 1.0 - c.a_c * x * x : 0.0;
        if (!plume::segment_blocked(w, s, cell)) continue;
        ++blocked_free;
        // Blocked: never the r_x r_y term; either r_x / 2 (around the edge) or nothing.
        bool edge = false;
        for (int a = 0; a < 4; ++a) {
          const Cell n = plume::moved(cell, a);
          edge = edge || (plume::is_free(w, n) && !plume::segment_blocked(w, s, n));
        }
        if (edge && r_x > 0) {
          ++around_edge;
          ASSERT_NEAR(f(r, col), r_x / 2 + r_m, 1e-12);
        } else {
          ++blocked_no_edge;
          ASSERT_NEAR(f(r, col), r_m, 1e-12) << "seed " << seed << " cell " << r << "," << col;
        }
      }
  }
  // The drawn layouts exercise every branch.
  EXPECT_GT(blocked_free, 1000);
  EXPECT_GT(around_edge, 100);
  EXPECT_GT(blocked_no_edge, 100);
}

TEST(EnvLambda, CellByCellQueriesInAnyOrderMatchTheField) {
  // The lazy per-cell cache gives the same values whatever order the cells are asked in.
  const EnvConfig c = EnvConfig::preset("all_random");
  Env a(c), b(c);
  plume::Rng order(17);
  for (std::uint64_t seed = 0; seed < 200; ++seed) {
    a.reset(seed);
    b.reset(seed);
    std::vector<int> cells(100);
    for (int i = 0; i < 100; ++i) cells[i] = i;
    for (int i = 99; i > 0; --i) std::swap(cells[i], cells[order.below(static_cast<std::uint32_t>(i + 1))]);
    std::vector<double> got(100);
    for (int i : cells) got[i] = a.expected_reading({i / 10, i % 10});
    const plume::Field f = b.expected_reading_field();
    for (int i = 0; i < 100; ++i) ASSERT_EQ(got[i], f(i / 10, i % 10));
  }
}

TEST(EnvLambda, OffGridCellThrows) {
  Env env(EnvConfig{});
  env.reset(0);
  EXPECT_THROW(env.expected_reading({10, 0}), std::invalid_argument);
  EXPECT_THROW(env.expected_reading({0, -1}), std::invalid_argument);
  EXPECT_NO_THROW(env.expected_reading({9, 9}));
}

TEST(EnvLambda, ConfiguredParametersReachTheField) {
  EnvConfig c = EnvConfig::preset("no_walls");
  c.a_w = 2.0;
  c.a_d = 0.1;
  c.a_c = 0.04;
  c.a_r = 0.5;
  c.a_s = 3.0;
  Env env(c);
  env.reset(12);
  const plume::Field f = env.expected_reading_field();
  const plume::Field ref =
      plume_test::reference_lambda_field(plume::PlumeParams::from(c), env.walls(), env.source(), env.wind_angle());
  EXPECT_TRUE((f == ref).all());
  // At the source: 3 * (1 + 1/0.5) = 9
  EXPECT_NEAR(env.expected_reading(env.source()), 9.0, 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Readings (Eq. 8): Poisson(lambda) at the current cell, drawn afresh at every visit.

TEST(EnvReadings, StartReadingsAveragePoissonLambda) {
  Env env(EnvConfig::preset("all_random"));
  double sum_c = 0, sum_lambda = 0;
  for (std::uint64_t seed = 0; seed < 20000; ++seed) {
    env.reset(seed);
    sum_c += env.last_reading();
    sum_lambda += env.expected_reading(env.start());
  }
  // Sum of Poissons: variance = sum of lambdas.
  EXPECT_NEAR(sum_c, sum_lambda, 5 * std::sqrt(sum_lambda)) << sum_c << " vs " << sum_lambda;
}

TEST(EnvReadings, RevisitsDrawAfresh) {
  EnvConfig c = EnvConfig::preset("fixed_start");
  c.episode_length = 4001;
  // Bounce between (3,3) and (3,4), far from the source, where lambda is not tiny.
  const auto seeds = plume_test::find_seeds(c, 3, [](Env& e) {
    return plume::manhattan(e.source(), {3, 4}) >= 2 && e.expected_reading({3, 3}) > 0.3;
  });
  ASSERT_EQ(seeds.size(), 3u);
  Env env(c);
  for (const std::uint64_t seed : seeds) {
    env.reset(seed);
    const double lambda = env.expected_reading({3, 3});
    double sum = 0, sum_sq = 0;
    int n = 0;
    std::set<int> values;
    for (int k = 0; k < 2000; ++k) {
      env.step(kRight);
      env.step(kLeft);
      const int v = env.last_reading();
      ASSERT_EQ(obs_at(env.obs(), c, plume::kReading, 3, 3), static_cast<float>(v));
      values.insert(v);
      sum += v;
      sum_sq += double(v) * v;
      ++n;
    }
    const double mean = sum / n, var = sum_sq / n - mean * mean;
    EXPECT_GT(values.size(), 1u);
    EXPECT_NEAR(mean, lambda, 5 * std::sqrt(lambda / n));
    EXPECT_NEAR(var, lambda, 5 * std::sqrt((lambda + 2 * lambda * lambda) / n));
  }
}

// ---------------------------------------------------------------------------------------------
// Determinism

struct Trace {
  std::vector<std::vector<float>> obs;
  std::vector<float> rewards;
  std::vector<int> readings;
  std::vector<int> flags;
  std::vector<int> walls;
  Cell source, start;
  double wind;
};

Trace play(const EnvConfig& c, std::uint64_t seed, const std::vector<int>& actions) {
  Env env(c);
  env.reset(seed);
  Trace t;
  t.walls.assign(env.walls().data(), env.walls().data() + env.walls().size());
  t.source = env.source();
  t.start = env.start();
  t.wind = env.wind_angle();
  t.obs.push_back(snapshot(env));
  t.readings.push_back(env.last_reading());
  for (int a : actions) {
    if (env.done()) break;
    const StepResult r = env.step(a);
    t.obs.push_back(snapshot(env));
    t.rewards.push_back(r.reward);
    t.readings.push_back(env.last_reading());
    t.flags.push_back(r.terminated * 4 + r.truncated * 2 + r.success);
  }
  return t;
}

TEST(EnvDeterminism, SameSeedSameEpisode) {
  const EnvConfig c = EnvConfig::preset("all_random");
  plume::Rng rng(8);
  for (std::uint64_t seed : {0ULL, 1ULL, 77ULL, 123456789ULL, (1ULL << 62) + 5}) {
    std::vector<int> actions(60);
    for (int& a : actions) a = static_cast<int>(rng.below(4));
    const Trace a = play(c, seed, actions), b = play(c, seed, actions);
    EXPECT_EQ(a.walls, b.walls);
    EXPECT_EQ(a.source, b.source);
    EXPECT_EQ(a.start, b.start);
    EXPECT_EQ(a.wind, b.wind);
    EXPECT_EQ(a.obs, b.obs);
    EXPECT_EQ(a.rewards, b.rewards);
    EXPECT_EQ(a.readings, b.readings);
    EXPECT_EQ(a.flags, b.flags);
  }
}

TEST(EnvDeterminism, LayoutDoesNotDependOnThePolicy) {
  const EnvConfig c = EnvConfig::preset("all_random");
  const Trace a = play(c, 9, {0, 0, 0}), b = play(c, 9, {3, 1, 2, 2});
  EXPECT_EQ(a.walls, b.walls);
  EXPECT_EQ(a.source, b.source);
  EXPECT_EQ(a.wind, b.wind);
  EXPECT_EQ(a.obs[0], b.obs[0]);
}

TEST(EnvDeterminism, DifferentSeedsDiffer) {
  const EnvConfig c = EnvConfig::preset("all_random");
  std::set<std::vector<int>> layouts;
  std::set<double> winds;
  for (std::uint64_t seed = 0; seed < 50; ++seed) {
    const Trace t = play(c, seed, {});
    layouts.insert(t.walls);
    winds.insert(t.wind);
  }
  EXPECT_GT(layouts.size(), 45u);
  EXPECT_EQ(winds.size(), 50u);
}

}  // namespace

namespace {

TEST(SourceBelief, RefusesABrokenSensorReadingAndAnOffGridCell) {
  plume::EnvConfig c;
  plume::Env env(c);
  env.reset(11);
  plume::SourceBelief belief;
  belief.reset(env);
  const std::vector<double> before = belief.probabilities();
  EXPECT_THROW(belief.observe(env.position(), -1), std::invalid_argument);
  EXPECT_THROW(belief.observe({-1, 0}, 0), std::invalid_argument);
  EXPECT_THROW(belief.observe({0, c.width}, 0), std::invalid_argument);
  EXPECT_EQ(belief.probabilities(), before);  // nothing was learnt from them
  belief.observe(env.position(), 0);
  double total = 0.0;
  for (const double p : belief.probabilities()) total += p;
  EXPECT_NEAR(total, 1.0, 1e-12);
}

// Its columns are a bounded cache: a whole search on a large grid, and one belief reused on
// grids of other sizes, give the posterior of beliefs that never evict (fresh ones per step).
TEST(SourceBelief, ABoundedColumnCacheChangesNothingAcrossSearchesAndGrids) {
  plume::SourceBelief reused;
  std::size_t total = 0;
  for (const plume::EnvConfig& c : {EnvConfig::preset("warehouse"), EnvConfig::preset("all_random"), EnvConfig::preset("room"),
                                    EnvConfig::preset("all_random").at_size(60, 30, 1.0)}) {
    plume::Env env(c);
    env.reset(5);
    reused.reset(env);
    plume::SourceBelief fresh;
    fresh.reset(env);
    plume::Rng moves(3);
    std::vector<std::pair<plume::Cell, int>> readings;
    for (int step = 0; step < 300 && !env.done(); ++step) {
      reused.observe(env.position(), env.last_reading());
      readings.emplace_back(env.position(), env.last_reading());
      for (int a = 0; a < plume::kNumActions; ++a)  // the searcher asks for the cells around
        if (plume::is_free(env.walls(), plume::moved(env.position(), a))) reused.lambda_at(plume::moved(env.position(), a));
      int action = static_cast<int>(moves.below(plume::kNumActions));
      while (!plume::is_free(env.walls(), plume::moved(env.position(), action))) action = (action + 1) % plume::kNumActions;
      env.step(action);
    }
    fresh.reset(env.config(), env.walls(), env.start(), env.wind_angle());
    for (const auto& [cell, reading] : readings) fresh.observe(cell, reading);
    EXPECT_EQ(reused.probabilities(), fresh.probabilities()) << c.height << " x " << c.width;
    total += readings.size();
  }
  EXPECT_GT(total, 4u * plume::SourceBelief::kCachedColumns);  // the cache filled and evicted
}

TEST(SourceBelief, RefusesHypothesesThatWouldNeedMoreMemoryThanItsLimit) {
  EnvConfig c;
  c.height = c.width = plume::kMaxGridSize;
  const plume::WallMap walls = plume::WallMap::Zero(c.height, c.width);
  plume::SourceBelief belief;
  try {
    belief.reset(c, walls, {0, 0}, 0.0, std::vector<plume::PlumeHypothesis>(400));
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("hypotheses: 400 of them on a 128 x 128 grid need"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(belief.reset(c, walls, {0, 0}, 0.0, std::vector<plume::PlumeHypothesis>(4)));
}

}  // namespace

namespace {

// A simulated episode's record: what a robot would have logged, and the move the simulator's
// policy made at each reading.
struct Logged {
  plume::Cell position;
  int reading;
  int move;
};

TEST(ReadingSearcher, ReplayingAnEpisodeGivesTheSimulatorsMovesAndPosterior) {
  for (const std::string name : {"infotaxis", "space_aware_infotaxis", "sweep_infotaxis"}) {
    for (const std::string preset : {"all_random", "no_walls"}) {
      const plume::EnvConfig config = plume::EnvConfig::preset(preset);
      for (std::uint64_t seed = 0; seed < 8; ++seed) {
        plume::Env env(config);
        env.reset(seed);
        const plume::WallMap walls = env.walls();  // the robot's own copy of its map
        const plume::Cell start = env.position();
        const double wind = env.wind_angle();
        const auto policy = plume::make_policy(name);
        policy->begin_episode(env, plume::policy_seed(seed));
        std::vector<Logged> log;
        while (!env.done()) {
          const int move = policy->act(env);
          log.push_back({env.position(), env.last_reading(), move});
          env.step(move);
        }
        plume::ReadingSearcher searcher(name);
        searcher.begin(config, walls, start, wind);
        plume::SourceBelief reference;
        reference.reset(config, walls, start, wind);
        for (const Logged& step : log) {
          ASSERT_EQ(searcher.next_move(step.position, static_cast<double>(step.reading)), step.move)
              << name << " " << preset << " seed " << seed;
          reference.observe(step.position, step.reading);
          for (std::size_t i = 0; i < reference.probabilities().size(); ++i)
            ASSERT_NEAR(searcher.posterior()[i], reference.probabilities()[i], 1e-12);
        }
      }
    }
  }
}

TEST(ReadingSearcher, TheSweepAndTheWalkMoveAsSpaceAwareInfotaxisFromTheFirstReadingOn) {
  for (const std::string name : {"sweep_infotaxis", "walk_infotaxis"}) {
    int blind_moves = 0, blind_differs = 0, after = 0;
    for (const std::string preset : {"all_random", "no_walls"}) {
      const plume::EnvConfig config = plume::EnvConfig::preset(preset);
      for (std::uint64_t seed = 0; seed < 12; ++seed) {
        plume::Env env(config);
        env.reset(seed);
        plume::ReadingSearcher planned(name), space_aware("space_aware_infotaxis");
        planned.begin(config, env.walls(), env.position(), env.wind_angle());
        space_aware.begin(config, env.walls(), env.position(), env.wind_angle());
        bool met = false;
        while (!env.done()) {
          const double reading = env.last_reading();
          met = met || reading > 0;
          const int move = planned.next_move(env.position(), reading);
          const int reference = space_aware.next_move(env.position(), reading);  // both keep the same posterior
          if (met) {
            ASSERT_EQ(move, reference) << name << " " << preset << " seed " << seed << " step " << env.steps();
            ++after;
          } else {
            ++blind_moves;
            blind_differs += move != reference;
          }
          env.step(move);
        }
      }
    }
    EXPECT_GT(after, 50) << name;
    EXPECT_GT(blind_differs, blind_moves / 10) << name << ": " << blind_moves << " blind moves";  // not SAI before it
  }
}

TEST(ReadingSearcher, TheWalkIsTheSweepAmongWallsAndItsOwnInTheOpen) {
  int open_blind_moves = 0, open_differs = 0;
  for (const std::string preset : {"all_random", "no_walls"}) {
    const plume::EnvConfig config = plume::EnvConfig::preset(preset).at_size(20, 20, 0.5);
    for (std::uint64_t seed = 0; seed < 8; ++seed) {
      plume::Env env(config);
      env.reset(seed);
      ASSERT_EQ((env.walls() != 0).any(), preset == "all_random");
      plume::ReadingSearcher walk("walk_infotaxis"), sweep("sweep_infotaxis");
      walk.begin(config, env.walls(), env.position(), env.wind_angle());
      sweep.begin(config, env.walls(), env.position(), env.wind_angle());
      bool met = false;
      while (!env.done()) {
        met = met || env.last_reading() > 0;
        const int move = walk.next_move(env.position(), env.last_reading());
        const int reference = sweep.next_move(env.position(), env.last_reading());
        if (preset == "all_random") ASSERT_EQ(move, reference) << "seed " << seed << " step " << env.steps();
        if (preset == "no_walls" && !met) {
          ++open_blind_moves;
          open_differs += move != reference;
        }
        env.step(move);
      }
    }
  }
  EXPECT_GT(open_differs, open_blind_moves / 20) << open_blind_moves << " blind moves in the open";
}

TEST(BlindWalk, HeadsForACertainSourceLeadsARobotBackOntoItsWalkAndPlansAgainFartherOff) {
  // The source is certainly at (3, 10), downwind of nothing the robot passes: the walk of least
  // wait runs straight along row 3.
  plume::EnvConfig config = plume::EnvConfig::preset("no_walls");
  config.height = config.width = 12;
  const plume::WallMap open = plume::WallMap::Zero(12, 12);
  plume::SourceBelief belief;
  belief.reset(config, open, {3, 2}, 0.0);
  std::vector<double> p(144, 0.0);
  p[3 * 12 + 10] = 1.0;
  belief.set_probabilities(p);
  plume::BlindWalk walk;
  walk.reset();
  EXPECT_EQ(walk.next_move(belief, {3, 2}), 3);  // right, onto (3, 3)
  // A step up instead, to (2, 2): two moves from (3, 3), led back by the first move that gets
  // within one of it (down, to (3, 2)).
  EXPECT_EQ(walk.next_move(belief, {2, 2}), 1);
  EXPECT_EQ(walk.next_move(belief, {3, 2}), 3);  // and on along the walk
  EXPECT_EQ(walk.next_move(belief, {3, 3}), 3);
  // Five cells off, below the source: planned again from there, straight up at it.
  EXPECT_EQ(walk.next_move(belief, {8, 10}), 0);
  // A wall at column 3 over rows 0-4 beside the robot: down to the gap at row 5, as the sweep.
  plume::WallMap walls = plume::WallMap::Zero(12, 12);
  for (int row = 0; row <= 4; ++row) walls(row, 3) = 1;
  plume::SourceBelief walled;
  walled.reset(config, walls, {2, 2}, 0.0);
  walled.set_probabilities(p);
  walk.reset();
  EXPECT_EQ(walk.next_move(walled, {2, 2}), 1);
}

TEST(BlindSweep, WalksAroundAWallToTheLikelySourceAndNotIntoIt) {
  // The source is certainly at (3, 6), the wind blows east (away from the robot at (2, 2)), and a
  // wall at column 3 over rows 0-4 stands between them, right beside the robot: the walk of least
  // wait goes down to the gap at row 5, not up (closed off) nor left (away).
  plume::EnvConfig config = plume::EnvConfig::preset("no_walls");
  config.height = config.width = 12;
  plume::WallMap walls = plume::WallMap::Zero(12, 12);
  for (int row = 0; row <= 4; ++row) walls(row, 3) = 1;
  plume::SourceBelief belief;
  belief.reset(config, walls, {2, 2}, 0.0);
  std::vector<double> p(144, 0.0);
  p[3 * 12 + 6] = 1.0;
  belief.set_probabilities(p);
  plume::BlindSweep sweep;
  sweep.reset();
  EXPECT_EQ(sweep.first_move(belief, {2, 2}), 1);  // down
  // The same certainty with no wall: straight at it.
  plume::WallMap open = plume::WallMap::Zero(12, 12);
  plume::SourceBelief open_belief;
  open_belief.reset(config, open, {3, 2}, 0.0);
  open_belief.set_probabilities(p);
  sweep.reset();
  EXPECT_EQ(sweep.first_move(open_belief, {3, 2}), 3);  // right
}

TEST(ReadingSearcher, RefusesBadInputNamingTheValue) {
  const plume::EnvConfig config = plume::EnvConfig::preset("all_random");
  plume::WallMap walls = plume::WallMap::Zero(10, 10);
  walls(2, 2) = 1;
  EXPECT_THROW(plume::ReadingSearcher("greedy"), std::invalid_argument);
  try {
    plume::ReadingSearcher unknown("sweep");
    ADD_FAILURE() << "accepted 'sweep'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("walk_infotaxis, got 'sweep'"), std::string::npos) << e.what();
  }
  plume::ReadingSearcher searcher("space_aware_infotaxis");
  EXPECT_THROW(searcher.next_move({0, 0}, 0.0), std::logic_error);  // before begin()
  auto expect_message = [](auto call, const std::string& piece) {
    try {
      call();
      ADD_FAILURE() << "accepted; expected a message with '" << piece << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(piece), std::string::npos) << e.what();
    }
  };
  expect_message([&] { searcher.begin(config, plume::WallMap::Zero(9, 10), {0, 0}, 0.0); }, "9 x 10");
  expect_message([&] { searcher.begin(config, walls, {2, 2}, 0.0); }, "start (2, 2)");
  expect_message([&] { searcher.begin(config, walls, {0, 0}, std::nan("")); }, "wind_angle");
  searcher.begin(config, walls, {0, 0}, 1.0);
  expect_message([&] { searcher.next_move({2, 2}, 0.0); }, "position (2, 2)");
  expect_message([&] { searcher.next_move({-1, 0}, 0.0); }, "position (-1, 0)");
  expect_message([&] { searcher.next_move({0, 0}, -1.0); }, "reading");
  expect_message([&] { searcher.next_move({0, 0}, std::nan("")); }, "reading");
  expect_message([&] { searcher.next_move({0, 0}, 1.5); }, "reading");
  const int move = searcher.next_move({0, 0}, 0.0);
  EXPECT_TRUE(move == 1 || move == 3);  // down or right: the only moves on the grid from (0, 0)
}

}  // namespace

namespace {

TEST(GreedyMove, TheHighestFreeNeighbourFirstOnTiesAndBadInputRefused) {
  plume::WallMap walls = plume::WallMap::Zero(5, 5);
  walls(1, 2) = 1;  // above (2, 2)
  const double nan = std::nan("");
  // Up is a wall: its reading is ignored, even when NaN or huge.
  EXPECT_EQ(plume::greedy_move(walls, {2, 2}, {nan, 1.0, 3.0, 2.0}), 2);
  EXPECT_EQ(plume::greedy_move(walls, {2, 2}, {99.0, 4.0, 4.0, 4.0}), 1);                        // ties: first in action order
  EXPECT_EQ(plume::greedy_move(walls, {0, 0}, {nan, 0.0, nan, 0.0}), 1);                         // up and left are off the map
  EXPECT_THROW(plume::greedy_move(walls, {1, 2}, {0.0, 0.0, 0.0, 0.0}), std::invalid_argument);  // on a wall
  EXPECT_THROW(plume::greedy_move(walls, {5, 0}, {0.0, 0.0, 0.0, 0.0}), std::invalid_argument);  // off the map
  EXPECT_THROW(plume::greedy_move(walls, {2, 2}, {0.0, -1.0, 0.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(plume::greedy_move(walls, {2, 2}, {0.0, 0.0, nan, 0.0}), std::invalid_argument);
  // Random ties: each tied move, never a lower one.
  plume::Rng rng(5);
  int seen[4] = {0, 0, 0, 0};
  for (int i = 0; i < 400; ++i) ++seen[plume::greedy_move(walls, {2, 2}, {0.0, 4.0, 1.0, 4.0}, &rng)];
  EXPECT_EQ(seen[0] + seen[2], 0);
  EXPECT_GT(seen[1], 120);
  EXPECT_GT(seen[3], 120);
}

}  // namespace

// The belief observation: channel 4 is the posterior a SourceBelief gives when fed the robot's
// start, measured wind and readings; channels 0-3 are the paper observation's, bit for bit.
TEST(BeliefObservation, IsTheSourceBeliefOfTheReadingsAndLeavesThePaperChannels) {
  EnvConfig paper = EnvConfig::preset("all_random");
  EnvConfig belief_config = paper;
  belief_config.observation = plume::Observation::kBelief;
  EXPECT_EQ(paper.channels(), 4);
  EXPECT_EQ(belief_config.channels(), 5);
  EXPECT_EQ(belief_config.obs_size(), 5 * 100);
  Env env(belief_config), plain(paper);
  const int cells = paper.cells();
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    env.reset(seed);
    plain.reset(seed);
    plume::SourceBelief belief;
    belief.reset(belief_config, env.walls(), env.position(), env.measured_wind_angle());
    plume::Rng moves(seed);
    for (;;) {
      belief.observe(env.position(), env.last_reading());
      double total = 0.0;
      for (int i = 0; i < cells; ++i) {
        ASSERT_EQ(env.obs()[plume::kBelief * cells + i], static_cast<float>(belief.probabilities()[static_cast<std::size_t>(i)]));
        total += env.obs()[plume::kBelief * cells + i];
      }
      EXPECT_NEAR(total, 1.0, 1e-5);
      ASSERT_TRUE(std::equal(plain.obs(), plain.obs() + paper.obs_size(), env.obs()));
      const int action = static_cast<int>(moves.below(4));
      const StepResult a = env.step(action), b = plain.step(action);
      ASSERT_EQ(a.reward, b.reward);
      if (a.terminated || a.truncated) break;
    }
  }
}

TEST(BeliefObservation, ReasonsWithTheModelAndRefusesAModelOfAnotherGrid) {
  EnvConfig world = EnvConfig::preset("no_walls");
  world.observation = plume::Observation::kBelief;
  EnvConfig model = world;
  world.a_s = 4.0 * model.a_s;
  Env env(world, nullptr, model);
  env.reset(3);
  plume::SourceBelief belief;
  belief.reset(model, env.walls(), env.position(), env.measured_wind_angle());
  belief.observe(env.position(), env.last_reading());
  for (int i = 0; i < world.cells(); ++i)
    ASSERT_EQ(env.obs()[plume::kBelief * world.cells() + i],
              static_cast<float>(belief.probabilities()[static_cast<std::size_t>(i)]));
  EnvConfig other_grid = model;
  other_grid.height = 8;
  EXPECT_THROW(Env(world, nullptr, other_grid), std::invalid_argument);
}

// The belief_distance observation: channels 0-4 are the belief observation's, bit for bit, and
// channel 5 is sum_s P(s) BFS(cell, s) around the walls, or cells() where no walk reaches the
// start's region (walls, enclosed pockets).
// A new map every episode on all_random; one map kept across episodes on no_walls.
class BeliefDistanceObservation : public ::testing::TestWithParam<const char*> {};

TEST_P(BeliefDistanceObservation, IsTheMeanWalkToTheSourceUnderTheBelief) {
  EnvConfig belief_config = EnvConfig::preset(GetParam());
  belief_config.observation = plume::Observation::kBelief;
  EnvConfig config = belief_config;
  config.observation = plume::Observation::kBeliefDistance;
  EXPECT_EQ(config.channels(), 6);
  Env env(config), plain(belief_config);
  const int cells = config.cells();
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    env.reset(seed);
    plain.reset(seed);
    const std::vector<int> region = plume::bfs_distances(env.walls(), env.position());
    plume::Rng moves(seed);
    for (;;) {
      ASSERT_TRUE(std::equal(plain.obs(), plain.obs() + belief_config.obs_size(), env.obs()));
      const float* p = env.obs() + plume::kBelief * cells;
      for (int c = 0; c < cells; ++c) {
        const float got = env.obs()[plume::kExpectedDistance * cells + c];
        if (region[static_cast<std::size_t>(c)] == plume::kUnreachable) {
          ASSERT_EQ(got, static_cast<float>(cells));
          continue;
        }
        const std::vector<int> walk = plume::bfs_distances(env.walls(), {c / config.width, c % config.width});
        double expected = 0.0;
        for (int s = 0; s < cells; ++s)
          if (p[s] > 0.0f) expected += static_cast<double>(p[s]) * walk[static_cast<std::size_t>(s)];
        ASSERT_NEAR(got, expected, 1e-4 * (1.0 + expected));
      }
      const int action = static_cast<int>(moves.below(4));
      const StepResult a = env.step(action), b = plain.step(action);
      ASSERT_EQ(a.reward, b.reward);
      if (a.terminated || a.truncated) break;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Presets, BeliefDistanceObservation, ::testing::Values("all_random", "no_walls"),
                         [](const ::testing::TestParamInfo<const char*>& info) { return std::string(info.param); });

TEST(BeliefDistanceObservationGrid, IsRefusedAboveItsGridSize) {
  EnvConfig config;
  config.observation = plume::Observation::kBeliefDistance;
  config.height = config.width = 32;
  EXPECT_NO_THROW(config.validate());
  config.width = 33;
  try {
    config.validate();
    FAIL() << "a 32 x 33 grid was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "EnvConfig.observation belief_distance needs height x width <= 1024 cells (it keeps the walking distance "
                 "of every pair), got 32 x 33");
  }
}
