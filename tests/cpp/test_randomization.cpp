// Domain randomization (world fields drawn per episode) and the belief that marginalises over a
// prior on the model's unknowns.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "plume/belief.hpp"
#include "plume/env.hpp"
#include "plume/policies.hpp"
#include "plume/randomization.hpp"
#include "plume/vec_env.hpp"

namespace {

using plume::Env;
using plume::EnvConfig;
using plume::FieldRange;
using plume::PlumeHypothesis;
using plume::Randomization;

Randomization grid_ranges() {
  return Randomization({{"sensor_dropout", 0.0, 0.5},
                        {"a_s", 0.25, 4.0},
                        {"wind_offset_deg", -90.0, 90.0},
                        {"sensor_background", 0.0, 1.0},
                        {"wind_drift_deg", 0.0, 20.0}});
}

void expect_invalid(const std::vector<FieldRange>& ranges, const std::string& part) {
  try {
    Randomization(ranges).validate(EnvConfig::preset("no_walls"));
    FAIL() << "accepted ranges that should fail with '" << part << "'";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find(part), std::string::npos) << error.what();
  }
}

TEST(Randomization, RefusesBadRangesNamingTheFieldAndRange) {
  expect_invalid({{"a_c", 0.0, 1.0}}, "unknown field 'a_c'");
  expect_invalid({{"a_s", 4.0, 0.25}}, "a_s=4:0.25: LOW must be <= HIGH");
  expect_invalid({{"wind_offset_deg", 0.0, INFINITY}}, "wind_offset_deg=0:inf: LOW and HIGH must be finite");
  expect_invalid({{"a_s", 0.5, 1.0}, {"a_s", 1.0, 2.0}}, "'a_s' is given twice");
  expect_invalid({{"sensor_dropout", 0.0, 2.0}}, "sensor_dropout=0:2: EnvConfig.sensor_dropout must be a probability");
  expect_invalid({{"sensor_background", -1.0, 0.0}}, "sensor_background=-1:0: EnvConfig.sensor_background");
  // Each end valid alone, but not together: the peak reading gain a_s (1 + 1/a_r) + background.
  expect_invalid({{"a_s", 1.0, 5e5}, {"sensor_gain", 1.0, 3.0}}, "every field at its HIGH together");
  EXPECT_NO_THROW(grid_ranges().validate(EnvConfig::preset("no_walls")));
  EXPECT_THROW(Env(EnvConfig::preset("no_walls"), nullptr, std::nullopt, Randomization({{"sensor_gain", -1.0, 1.0}})),
               std::invalid_argument);
}

TEST(Randomization, DrawsEachFieldInItsRangeFromTheEpisodeSeedAndLeavesTheLayout) {
  const EnvConfig base = EnvConfig::preset("all_random");
  const Randomization ranges = grid_ranges();
  Env randomized(base, nullptr, std::nullopt, ranges), plain(base), again(base, nullptr, std::nullopt, ranges);
  double lowest = INFINITY, highest = -INFINITY;
  for (std::uint64_t seed = 0; seed < 300; ++seed) {
    randomized.reset(seed);
    plain.reset(seed);
    again.reset(seed);
    const EnvConfig& world = randomized.config();
    for (const FieldRange& r : ranges.ranges()) {
      const double value = r.field == "a_s"                 ? world.a_s
                           : r.field == "wind_offset_deg"   ? world.wind_offset_deg
                           : r.field == "wind_drift_deg"    ? world.wind_drift_deg
                           : r.field == "sensor_background" ? world.sensor_background
                                                            : world.sensor_dropout;
      ASSERT_GE(value, r.low) << r.field;
      ASSERT_LE(value, r.high) << r.field;
    }
    lowest = std::min(lowest, world.a_s);
    highest = std::max(highest, world.a_s);
    EXPECT_EQ(world.a_s, again.config().a_s);  // the same seed draws the same world
    EXPECT_EQ(world.sensor_dropout, again.config().sensor_dropout);
    EXPECT_EQ(randomized.model().a_s, base.a_s);  // the model stays the world as given
    EXPECT_EQ(randomized.model().sensor_background, 0.0);
    EXPECT_TRUE((randomized.walls() == plain.walls()).all());
    EXPECT_EQ(randomized.source(), plain.source());
    EXPECT_EQ(randomized.start(), plain.start());
    EXPECT_EQ(randomized.wind_angle(), plain.wind_angle());
  }
  EXPECT_LT(lowest, 0.25 + 0.1 * 3.75);  // the draws cover the range
  EXPECT_GT(highest, 4.0 - 0.1 * 3.75);
}

// Found by fuzz_env: a range as wide as the doubles drew an infinite wind offset.
TEST(Randomization, TheWidestRangeStillDrawsFiniteValuesInsideIt) {
  const double big = std::numeric_limits<double>::max();
  const Randomization widest({{"wind_offset_deg", -big, big}});
  for (std::uint64_t seed = 0; seed < 100; ++seed) {
    const EnvConfig world = widest.draw(EnvConfig{}, seed);
    ASSERT_TRUE(std::isfinite(world.wind_offset_deg));
    EXPECT_NO_THROW(world.validate());
  }
}

TEST(Randomization, TheOrderOfTheRangesDoesNotChangeTheDraws) {
  const Randomization a({{"a_s", 0.5, 2.0}, {"sensor_gain", 0.5, 1.5}});
  const Randomization b({{"sensor_gain", 0.5, 1.5}, {"a_s", 0.5, 2.0}});
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    const EnvConfig x = a.draw(EnvConfig{}, seed), y = b.draw(EnvConfig{}, seed);
    EXPECT_EQ(x.a_s, y.a_s);
    EXPECT_EQ(x.sensor_gain, y.sensor_gain);
  }
}

// A range of one value is that world: the draws reach the plume, the readings and the teacher's
// model exactly as a perturbed world with a separate model does.
TEST(Randomization, APointRangeIsThePerturbedWorldWithTheGivenConfigAsItsModel) {
  EnvConfig base = EnvConfig::preset("all_random");
  base.observation = plume::Observation::kBelief;
  EnvConfig world = base;
  world.a_s = 3.0;
  world.sensor_background = 0.5;
  const Randomization point({{"a_s", 3.0, 3.0}, {"sensor_background", 0.5, 0.5}});
  Env randomized(base, nullptr, std::nullopt, point), perturbed(world, nullptr, base);
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    randomized.reset(seed);
    perturbed.reset(seed);
    ASSERT_TRUE((randomized.expected_reading_field() == perturbed.expected_reading_field()).all());
    plume::Rng moves(seed);
    for (;;) {
      ASSERT_TRUE(std::equal(randomized.obs(), randomized.obs() + base.obs_size(), perturbed.obs()));
      const int action = static_cast<int>(moves.below(4));
      const auto a = randomized.step(action), b = perturbed.step(action);
      ASSERT_EQ(a.reward, b.reward);
      if (a.terminated || a.truncated) break;
    }
  }
  std::vector<std::uint64_t> seeds;
  for (std::uint64_t i = 0; i < 30; ++i) seeds.push_back(plume::stream_episode_seed(plume::SeedStream::kTest, 0, i));
  auto teacher = plume::make_policy("space_aware_infotaxis");
  plume::PolicyOptions with_model;
  with_model.model = base;
  auto told = plume::make_policy("space_aware_infotaxis", with_model);
  const auto a = plume::evaluate_policy(base, *teacher, seeds, point);
  const auto b = plume::evaluate_policy(world, *told, seeds);
  for (std::size_t i = 0; i < seeds.size(); ++i) {
    EXPECT_EQ(a[i].steps, b[i].steps);
    EXPECT_EQ(a[i].success, b[i].success);
  }
}

TEST(Randomization, VecEnvDrawsEveryEnvsWorld) {
  const Randomization ranges({{"a_s", 0.25, 4.0}});
  plume::VecEnv envs(EnvConfig::preset("no_walls"), 8, 5, plume::SeedStream::kTrain, nullptr, false, std::nullopt, ranges);
  envs.reset();
  std::vector<double> drawn;
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(envs.env(i).config().a_s, ranges.draw(EnvConfig::preset("no_walls"), envs.episode_seed_of(i, 0)).a_s);
    drawn.push_back(envs.env(i).config().a_s);
  }
  EXPECT_NE(drawn[0], drawn[1]);
  EXPECT_THROW(plume::VecEnv(EnvConfig::preset("no_walls"), 2, 0, plume::SeedStream::kTrain, nullptr, false, std::nullopt,
                             Randomization({{"sensor_dropout", 0.0, 1.5}})),
               std::invalid_argument);
}

std::vector<PlumeHypothesis> prior_grid() {
  std::vector<PlumeHypothesis> grid;
  for (const double scale : {0.25, 1.0, 4.0})
    for (const double offset : {-60.0, 0.0, 60.0}) grid.push_back({scale, offset, 0.0});
  grid.push_back({1.0, 0.0, 0.5});
  return grid;
}

double log_poisson(int k, double lambda) { return k * std::log(lambda) - lambda - std::lgamma(k + 1.0); }

// The marginal posterior against a brute-force one: the prior times the product of every
// reading's Poisson likelihood, per (hypothesis, cell), recomputed from Eq. 4-7 (no walls).
TEST(MarginalBelief, IsTheMixturePosteriorOverHypothesesAndCells) {
  const EnvConfig config = EnvConfig::preset("no_walls");
  const plume::PlumeParams params = plume::PlumeParams::from(config);
  const std::vector<PlumeHypothesis> grid = prior_grid();
  Env env(config);
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    env.reset(seed);
    plume::SourceBelief belief;
    belief.reset(config, env.walls(), env.position(), env.wind_angle(), grid);
    std::vector<double> log_weight(grid.size() * config.cells(), 0.0);
    std::vector<bool> candidate(config.cells());
    for (int i = 0; i < config.cells(); ++i)
      candidate[i] = plume::manhattan(env.start(), {i / config.width, i % config.width}) >= config.min_start_distance;
    plume::Rng moves(seed);
    for (;;) {
      const plume::Cell p = env.position();
      belief.observe(p, env.last_reading());
      for (std::size_t h = 0; h < grid.size(); ++h) {
        const plume::WindFrame wind(env.wind_angle() - grid[h].wind_offset_deg * 6.283185307179586 / 360.0);
        for (int i = 0; i < config.cells(); ++i) {
          const plume::Cell s{i / config.width, i % config.width};
          double x, y;
          wind.coordinates(s, p, &x, &y);
          const bool possible = x >= 0.0 && x * x * params.a_c <= 1.0;
          const double lambda =
              grid[h].release_scale * plume::expected_reading(params, x, y, possible, false) + grid[h].background;
          log_weight[h * config.cells() + i] += log_poisson(env.last_reading(), lambda);
        }
      }
      for (int i = 0; i < config.cells(); ++i)
        if (plume::manhattan(p, {i / config.width, i % config.width}) <= config.success_distance) candidate[i] = false;
      double top = -INFINITY;
      for (std::size_t k = 0; k < log_weight.size(); ++k)
        if (candidate[k % config.cells()]) top = std::max(top, log_weight[k]);
      std::vector<double> cells(config.cells(), 0.0), hypotheses(grid.size(), 0.0);
      double total = 0.0;
      for (std::size_t k = 0; k < log_weight.size(); ++k) {
        if (!candidate[k % config.cells()]) continue;
        const double w = std::exp(log_weight[k] - top);
        cells[k % config.cells()] += w;
        hypotheses[k / config.cells()] += w;
        total += w;
      }
      for (int i = 0; i < config.cells(); ++i) ASSERT_NEAR(belief.probabilities()[i], cells[i] / total, 1e-9);
      const std::vector<double> p_h = belief.hypothesis_probabilities();
      for (std::size_t h = 0; h < grid.size(); ++h) ASSERT_NEAR(p_h[h], hypotheses[h] / total, 1e-9);
      const auto r = env.step(static_cast<int>(moves.below(4)));
      if (r.terminated || r.truncated) break;
    }
  }
}

// Two copies of the exact model are the exact model: the same posterior and move scores.
TEST(MarginalBelief, RepeatedExactHypothesesGiveTheExactPosteriorAndScores) {
  const EnvConfig config = EnvConfig::preset("all_random");
  Env env(config);
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    env.reset(seed);
    plume::SourceBelief exact, doubled;
    exact.reset(config, env.walls(), env.position(), env.wind_angle());
    doubled.reset(config, env.walls(), env.position(), env.wind_angle(), {PlumeHypothesis{}, PlumeHypothesis{}});
    plume::Rng moves(seed);
    for (;;) {
      exact.observe(env.position(), env.last_reading());
      doubled.observe(env.position(), env.last_reading());
      for (int i = 0; i < config.cells(); ++i) ASSERT_NEAR(exact.probabilities()[i], doubled.probabilities()[i], 1e-12);
      for (int a = 0; a < plume::kNumActions; ++a) {
        const plume::Cell next = plume::moved(env.position(), a);
        if (!plume::is_free(env.walls(), next)) continue;
        const plume::MoveScores x = plume::score_move(exact, next), y = plume::score_move(doubled, next);
        ASSERT_NEAR(x.expected_entropy, y.expected_entropy, 1e-9);
        ASSERT_NEAR(x.expected_space_aware, y.expected_space_aware, 1e-9);
        ASSERT_NEAR(x.p_found, y.p_found, 1e-12);
      }
      const auto r = env.step(static_cast<int>(moves.below(4)));
      if (r.terminated || r.truncated) break;
    }
  }
}

// Readings from a plume four times the model's make the x4 hypothesis the likeliest.
TEST(MarginalBelief, TheReadingsPickOutTheTrueReleaseRate) {
  EnvConfig model = EnvConfig::preset("no_walls");
  EnvConfig world = model;
  world.a_s = 4.0 * model.a_s;
  const std::vector<PlumeHypothesis> grid = {{0.25, 0.0, 0.0}, {1.0, 0.0, 0.0}, {4.0, 0.0, 0.0}};
  Env env(world, nullptr, model);
  auto searcher = plume::make_policy("space_aware_infotaxis");
  int right = 0;
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    env.reset(seed);
    plume::SourceBelief belief;
    belief.reset(model, env.walls(), env.position(), env.wind_angle(), grid);
    searcher->begin_episode(env, seed);
    for (;;) {
      belief.observe(env.position(), env.last_reading());
      const auto r = env.step(searcher->act(env));
      if (r.terminated || r.truncated) break;
    }
    const std::vector<double> p = belief.hypothesis_probabilities();
    right += p[2] > p[0] && p[2] > p[1];
  }
  EXPECT_GE(right, 15);
}

TEST(MarginalBelief, RefusesBadHypothesesNamingThem) {
  const EnvConfig config = EnvConfig::preset("no_walls");
  const plume::WallMap walls = plume::WallMap::Zero(config.height, config.width);
  plume::SourceBelief belief;
  auto refused = [&](const std::vector<PlumeHypothesis>& hypotheses, const std::string& part) {
    try {
      belief.reset(config, walls, {3, 3}, 0.0, hypotheses);
      ADD_FAILURE() << "accepted hypotheses that should fail with '" << part << "'";
    } catch (const std::invalid_argument& error) {
      EXPECT_NE(std::string(error.what()).find(part), std::string::npos) << error.what();
    }
  };
  refused({}, "at least one");
  refused({{1.0, 0.0, 0.0}, {-1.0, 0.0, 0.0}}, "hypotheses[1].release_scale");
  refused({{1e7, 0.0, 0.0}}, "hypotheses[0].release_scale");
  refused({{1.0, NAN, 0.0}}, "hypotheses[0].wind_offset_deg");
  refused({{1.0, 0.0, -0.5}}, "hypotheses[0].background");
}

}  // namespace
