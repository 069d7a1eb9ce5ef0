// Shared helpers of the GoogleTest suite: independent reference computations and invariant checks.
// Not a test source itself (CMake globs only tests/cpp/*.cpp).
// Why a second reference beside tests/python/numpy_reference.py: ctest must run on the library
// alone (no Python, as a robot's C++ build does), so these references rebuild the wall-blocking
// terms (A_b, A_o) from the library's own building blocks and check exact segment geometry;
// numpy_reference.py rewrites the whole model from the specification and checks the binding end
// to end. Where both check the same quantity (the expected-reading field), they meet the same
// C++ result from two independent sides.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "plume/config.hpp"
#include "plume/env.hpp"
#include "plume/grid.hpp"
#include "plume/plume_model.hpp"
#include "plume/rng.hpp"

namespace plume_test {

using plume::Cell;
using plume::WallMap;

constexpr double kTwoPi = 6.283185307179586476925286766559;

inline plume::PlumeParams default_params() { return plume::PlumeParams::from(plume::EnvConfig{}); }

// Observation value of channel `ch` at (row, col) of a 4 x H x W buffer.
inline float obs_at(const float* obs, const plume::EnvConfig& c, int ch, int row, int col) {
  return obs[(ch * c.height + row) * c.width + col];
}

inline WallMap walls_from(const std::vector<std::vector<int>>& rows) {
  WallMap w(static_cast<int>(rows.size()), static_cast<int>(rows[0].size()));
  for (int r = 0; r < w.rows(); ++r)
    for (int c = 0; c < w.cols(); ++c) w(r, c) = static_cast<std::uint8_t>(rows[r][c]);
  return w;
}

inline WallMap random_walls(plume::Rng& rng, int height, int width, double density) {
  WallMap w(height, width);
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) w(r, c) = rng.uniform() < density ? 1 : 0;
  return w;
}

// Brute-force, exact reference for segment_blocked: the segment a + t (b - a), t in [0, 1], meets
// the open square of cell (r, c) iff the open t-intervals where |row(t) - r| < 1/2 and
// |col(t) - c| < 1/2 overlap (inside [0, 1]). Interval ends are fractions compared exactly.
struct Fraction {
  long long num, den;  // den > 0
};
inline bool less(Fraction a, Fraction b) { return a.num * b.den < b.num * a.den; }

// Open interval of t where |a + t d - target| < 1/2, in halves: |2a + 2td - 2target| < 1.
// Returns false if empty; `all` if every t qualifies (d == 0 and a == target).
inline bool open_interval(int a, int d, int target, Fraction* lo, Fraction* hi, bool* all) {
  *all = false;
  if (d == 0) {
    if (a == target) {
      *all = true;
      return true;
    }
    return false;
  }
  // 2 t d in (2 (target - a) - 1, 2 (target - a) + 1)
  long long l = 2LL * (target - a) - 1, h = 2LL * (target - a) + 1, den = 2LL * d;
  if (den < 0) {
    den = -den;
    l = -l;
    h = -h;
    std::swap(l, h);
  }
  *lo = {l, den};
  *hi = {h, den};
  return true;
}

inline bool segment_enters_cell(Cell a, Cell b, Cell cell) {
  Fraction lo{0, 1}, hi{1, 1};  // closed [0, 1]; strict comparisons below with the open bounds
  Fraction rlo, rhi, clo, chi;
  bool rall, call;
  if (!open_interval(a.row, b.row - a.row, cell.row, &rlo, &rhi, &rall)) return false;
  if (!open_interval(a.col, b.col - a.col, cell.col, &clo, &chi, &call)) return false;
  // Intersection of the open intervals (L, H), then with [0, 1]: nonempty iff L < H, L < 1, H > 0.
  Fraction L{-1, 1}, H{2, 1};
  if (!rall) {
    if (less(L, rlo)) L = rlo;
    if (less(rhi, H)) H = rhi;
  }
  if (!call) {
    if (less(L, clo)) L = clo;
    if (less(chi, H)) H = chi;
  }
  return less(L, H) && less(L, hi) && less(lo, H);
}

inline bool reference_segment_blocked(const WallMap& walls, Cell a, Cell b) {
  for (int r = 0; r < walls.rows(); ++r)
    for (int c = 0; c < walls.cols(); ++c) {
      const Cell cell{r, c};
      if (cell == a || cell == b || walls(r, c) == 0) continue;
      if (segment_enters_cell(a, b, cell)) return true;
    }
  return false;
}

// Lambda over the grid recomputed from the public building blocks: A_b from segment_blocked,
// A_o from the free 4-neighbours' A_b, 0 on walls.
inline plume::Field reference_lambda_field(const plume::PlumeParams& p, const WallMap& walls, Cell source, double wind_angle) {
  const plume::WindFrame cells(wind_angle);  // distances in cells, turned into metres below
  plume::Field out(walls.rows(), walls.cols());
  auto airflow = [&](Cell c) { return !plume::segment_blocked(walls, source, c); };
  for (int r = 0; r < walls.rows(); ++r)
    for (int c = 0; c < walls.cols(); ++c) {
      const Cell cell{r, c};
      if (walls(r, c) != 0) {
        out(r, c) = 0.0;
        continue;
      }
      const bool ab = airflow(cell);
      bool ao = false;
      if (!ab) {
        for (int a = 0; a < plume::kNumActions; ++a) {
          const Cell n = plume::moved(cell, a);
          if (plume::is_free(walls, n) && airflow(n)) ao = true;
        }
      }
      double x, y;
      cells.coordinates(source, cell, &x, &y);
      x *= p.cell_m;
      y *= p.cell_m;
      out(r, c) = plume::expected_reading(p, x, y, ab, ao);
    }
  return out;
}

// Invariants every observation must satisfy, whatever happened before.
inline void expect_obs_invariants(const plume::Env& env, const float* obs) {
  const plume::EnvConfig& c = env.config();
  const float turns = static_cast<float>(env.wind_angle() / kTwoPi);
  int current = 0;
  for (int r = 0; r < c.height; ++r)
    for (int col = 0; col < c.width; ++col) {
      const float traj = obs_at(obs, c, plume::kTrajectory, r, col);
      const float reading = obs_at(obs, c, plume::kReading, r, col);
      const float wind = obs_at(obs, c, plume::kWind, r, col);
      const float wall = obs_at(obs, c, plume::kWalls, r, col);
      ASSERT_TRUE(traj == 0.0f || traj == 0.5f || traj == 1.0f) << traj;
      if (traj == 1.0f) {
        ++current;
        ASSERT_EQ(r, env.position().row);
        ASSERT_EQ(col, env.position().col);
        ASSERT_EQ(reading, static_cast<float>(env.last_reading()));
      }
      ASSERT_EQ(wall, env.walls()(r, col) != 0 ? 1.0f : 0.0f);
      ASSERT_GE(reading, 0.0f);
      ASSERT_EQ(reading, std::floor(reading));
      if (traj == 0.0f) {
        ASSERT_EQ(reading, 0.0f);
        ASSERT_EQ(wind, 0.0f);
      } else {
        ASSERT_EQ(wall, 0.0f);  // never visited a wall
        ASSERT_GE(wind, 0.0f);
        ASSERT_LT(wind, 1.0f);
        // float(angle / 2 pi), or 0 where that rounds up to 1.
        ASSERT_TRUE(wind == turns || (turns >= 1.0f && wind == 0.0f)) << wind << " vs " << turns;
      }
    }
  ASSERT_EQ(current, 1);
}

// Seeds (from 0 up) whose episode, under `config`, satisfies `pred(env)`; at most `count` of them.
template <typename Pred>
std::vector<std::uint64_t> find_seeds(const plume::EnvConfig& config, int count, Pred pred, int max_tries = 100000) {
  plume::Env env(config);
  std::vector<std::uint64_t> seeds;
  for (std::uint64_t s = 0; s < static_cast<std::uint64_t>(max_tries) && static_cast<int>(seeds.size()) < count; ++s) {
    env.reset(s);
    if (pred(env)) seeds.push_back(s);
  }
  return seeds;
}

}  // namespace plume_test
