// The paper's Eq. 4-7 (expected_reading), the wind frame, and PlumeField on hand-built walls.
//   r_y = exp(-2 (y / (a_w + a_d x))^2)
//   r_x = 1 - a_c x^2 for 0 <= x <= a_c^-1/2, else 0
//   r_m = 1 / (a_r (x^2 + y^2 + 1))
//   lambda = a_s (r_x r_y A_b + (r_x / 2) A_o + r_m)
// Expected values below were worked out by hand (calculator), intermediate values in comments.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "plume/plume_model.hpp"
#include "test_support.hpp"

namespace {

using plume::Cell;
using plume::expected_reading;
using plume::PlumeParams;
using plume::WallMap;
using plume::WindFrame;
using plume_test::default_params;

constexpr double kTol = 1e-12;
constexpr double kPi = 3.14159265358979323846;

TEST(ExpectedReading, DefaultParametersAreThePapersStartingValues) {
  const PlumeParams p = default_params();
  EXPECT_EQ(p.a_w, 1.0);
  EXPECT_EQ(p.a_d, 0.4);
  EXPECT_EQ(p.a_c, 0.01);
  EXPECT_EQ(p.a_r, 1.5);
  EXPECT_EQ(p.a_s, 1.0);
}

TEST(ExpectedReading, AtTheSource) {
  // x=0, y=0: r_x=1, width=1, r_y=1, r_m=1/1.5=0.666667 -> 1.666667
  EXPECT_NEAR(expected_reading(default_params(), 0, 0, true, false), 1.6666666666666667, kTol);
  // blocked (cannot happen at the source, but the formula): only r_m
  EXPECT_NEAR(expected_reading(default_params(), 0, 0, false, false), 0.6666666666666667, kTol);
}

TEST(ExpectedReading, DownwindWithAirflow) {
  const PlumeParams p = default_params();
  // x=1, y=0: r_x=0.99, r_y=1, r_m=1/(1.5*2)=0.333333 -> 1.323333
  EXPECT_NEAR(expected_reading(p, 1, 0, true, false), 1.3233333333333333, kTol);
  // x=2, y=1: r_x=1-0.04=0.96, width=1.8, r_y=exp(-2/3.24)=exp(-0.617284)=0.539408,
  //   r_m=1/(1.5*6)=0.111111 -> 0.96*0.539408+0.111111 = 0.628942
  EXPECT_NEAR(expected_reading(p, 2, 1, true, false), 0.6289423180592326, kTol);
  // x=3, y=1: r_x=0.91, width=2.2, r_y=exp(-2/4.84)=0.661515, r_m=1/(1.5*11)=0.060606 -> 0.662584
  EXPECT_NEAR(expected_reading(p, 3, 1, true, false), 0.6625843972469916, kTol);
  // x=5, y=-2: r_x=0.75, width=3, r_y=exp(-8/9)=0.411112, r_m=1/(1.5*30)=0.022222 -> 0.330556
  EXPECT_NEAR(expected_reading(p, 5, -2, true, false), 0.3305564401026128, kTol);
  // the sign of y does not matter
  EXPECT_NEAR(expected_reading(p, 5, 2, true, false), 0.3305564401026128, kTol);
  // x=9.9, y=0: r_x=1-0.9801=0.0199, r_y=1, r_m=1/(1.5*99.01)=0.0067333 -> 0.0266333
  EXPECT_NEAR(expected_reading(p, 9.9, 0, true, false), 0.02663332660000665, kTol);
}

TEST(ExpectedReading, AroundTheEdgeGivesHalfRx) {
  const PlumeParams p = default_params();
  // x=2, y=1, A_b=0, A_o=1: r_x/2=0.48, r_m=0.111111 -> 0.591111
  EXPECT_NEAR(expected_reading(p, 2, 1, false, true), 0.5911111111111111, kTol);
  // x=5, y=-2: 0.375 + 0.022222 = 0.397222
  EXPECT_NEAR(expected_reading(p, 5, -2, false, true), 0.3972222222222222, kTol);
  // x=3, y=0: 0.455 + 1/15 = 0.521667
  EXPECT_NEAR(expected_reading(p, 3, 0, false, true), 0.5216666666666667, kTol);
}

TEST(ExpectedReading, BlockedWithoutEdgeIsOnlyTheRandomWalk) {
  const PlumeParams p = default_params();
  // x=2, y=1: r_m=1/9 = 0.111111
  EXPECT_NEAR(expected_reading(p, 2, 1, false, false), 0.1111111111111111, kTol);
  // x=4, y=0: r_m=1/(1.5*17)=0.0392157
  EXPECT_NEAR(expected_reading(p, 4, 0, false, false), 0.0392156862745098, kTol);
}

TEST(ExpectedReading, UpwindIsOnlyTheRandomWalk) {
  const PlumeParams p = default_params();
  // x=-3, y=1: r_x=0, r_m=1/(1.5*11)=0.060606, whatever A_b and A_o say
  for (bool ab : {false, true})
    for (bool ao : {false, true}) EXPECT_NEAR(expected_reading(p, -3, 1, ab, ao), 0.06060606060606061, kTol);
  // just upwind of the source: x=-1e-9 -> r_x=0; r_m = 1/(1.5*(1+1e-18)) = 0.666667
  EXPECT_NEAR(expected_reading(p, -1e-9, 0, true, false), 0.6666666666666667, kTol);
  // far upwind with a_w=0, a_d=0.4: width 0.4*(-10) < 0 must never be used (r_x = 0 there)
  PlumeParams q = p;
  q.a_w = 0.0;
  const double v = expected_reading(q, -10, 1, true, false);  // r_m = 1/(1.5*102)
  EXPECT_TRUE(std::isfinite(v));
  EXPECT_NEAR(v, 1.0 / 153.0, kTol);
}

TEST(ExpectedReading, BeyondTheDecayDistance) {
  const PlumeParams p = default_params();  // a_c^-1/2 = 10
  // x=10: r_x = 1 - 0.01*100 = 0; r_m=1/(1.5*101)=0.00660066
  EXPECT_NEAR(expected_reading(p, 10, 0, true, false), 0.006600660066006601, kTol);
  // x=10.5: r_x = 0 (not the negative 1-1.1025); r_m=1/(1.5*111.25)=0.00599251
  EXPECT_NEAR(expected_reading(p, 10.5, 0, true, false), 0.00599250936329588, kTol);
  EXPECT_NEAR(expected_reading(p, 10.5, 0, false, true), 0.00599250936329588, kTol);
  // x=12, y=3: r_m=1/(1.5*154)=0.004329
  EXPECT_NEAR(expected_reading(p, 12, 3, true, false), 0.004329004329004329, kTol);
}

TEST(ExpectedReading, ZeroWidthAtTheSource) {
  PlumeParams p = default_params();
  p.a_w = 0.0;
  // x=0, y=0, a_w=0: width 0, the axis itself gets r_y=1 -> 1 + 0.666667
  EXPECT_NEAR(expected_reading(p, 0, 0, true, false), 1.6666666666666667, kTol);
  // x=0, y=1: r_y -> 0 (limit of exp(-2 (1/w)^2) as w -> 0), only r_m=1/3
  const double v = expected_reading(p, 0, 1, true, false);
  EXPECT_TRUE(std::isfinite(v));
  EXPECT_NEAR(v, 0.3333333333333333, kTol);
  // x=0, y=0.5: r_m = 1/(1.5*1.25) = 0.533333
  EXPECT_NEAR(expected_reading(p, 0, 0.5, true, false), 0.5333333333333333, kTol);
  // A_o still gives r_x/2 = 0.5: 0.5 + 1/3 = 0.833333
  EXPECT_NEAR(expected_reading(p, 0, 1, false, true), 0.8333333333333333, kTol);
  // x=1, y=1: width 0.4, r_y=exp(-12.5)=3.7267e-6, r_x=0.99, r_m=1/4.5 -> 0.2222259
  EXPECT_NEAR(expected_reading(p, 1, 1, true, false), 0.22222591160886257, kTol);
}

TEST(ExpectedReading, OtherParameters) {
  PlumeParams p{};
  p.a_w = 2.0;
  p.a_d = 0.1;
  p.a_c = 0.04;  // a_c^-1/2 = 5
  p.a_r = 0.5;
  p.a_s = 3.0;
  // x=3, y=2: r_x=1-0.36=0.64, width=2.3, r_y=exp(-2*(2/2.3)^2)=exp(-1.512287)=0.220405,
  //   r_m=1/(0.5*14)=0.142857 -> 3*(0.64*0.220405+0.142857) = 0.851750
  EXPECT_NEAR(expected_reading(p, 3, 2, true, false), 0.8517495284890778, kTol);
  // A_o: 3*(0.32+0.142857) = 1.388571
  EXPECT_NEAR(expected_reading(p, 3, 2, false, true), 1.3885714285714286, kTol);
  // blocked: 3*0.142857 = 0.428571
  EXPECT_NEAR(expected_reading(p, 3, 2, false, false), 0.42857142857142855, kTol);
  // x=0, y=3: r_x=1, width=2, r_y=exp(-4.5)=0.011109, r_m=1/(0.5*10)=0.2 -> 3*0.211109=0.633327
  EXPECT_NEAR(expected_reading(p, 0, 3, true, false), 0.6333269896147269, kTol);
  // x=4.9: r_x=1-0.04*24.01=0.0396, r_y=1, r_m=1/(0.5*25.01)=0.0799680 -> 3*0.1195680=0.358704
  EXPECT_NEAR(expected_reading(p, 4.9, 0, true, false), 0.35870403838464565, kTol);
  // x=5 (= a_c^-1/2): r_x=0, r_m=1/13 -> 3/13 = 0.230769
  EXPECT_NEAR(expected_reading(p, 5, 0, true, false), 0.23076923076923078, kTol);
  // x=5.5, y=1: beyond, r_m=1/(0.5*32.25) -> 3/16.125 = 0.186047
  EXPECT_NEAR(expected_reading(p, 5.5, 1, true, false), 0.18604651162790697, kTol);
  // upwind x=-1, y=-1: r_m=1/1.5 -> 2.0
  EXPECT_NEAR(expected_reading(p, -1, -1, true, true), 2.0, kTol);
  // a_s = 0: no gas at all
  p.a_s = 0.0;
  EXPECT_EQ(expected_reading(p, 1, 0, true, false), 0.0);
}

TEST(ExpectedReading, AlwaysPositiveAndFinite) {
  plume::Rng rng(7);
  for (int i = 0; i < 20000; ++i) {
    PlumeParams p{rng.uniform() * 3, rng.uniform(), 1e-4 + rng.uniform(), 0.1 + rng.uniform() * 3, 0.01 + rng.uniform() * 5};
    if (i % 5 == 0) p.a_w = 0.0;
    const double x = (rng.uniform() - 0.3) * 40, y = (rng.uniform() - 0.5) * 40;
    const double v = expected_reading(p, x, y, rng.below(2) == 0, rng.below(2) == 0);
    ASSERT_TRUE(std::isfinite(v));
    ASSERT_GT(v, 0.0);
    // bounded by a_s (1 + 1/a_r): every term is at most its value at the source
    ASSERT_LE(v, p.a_s * (1.0 + 1.0 / p.a_r) + 1e-12);
  }
}

// ---------------------------------------------------------------------------------------------
// WindFrame: angle 0 blows toward +column (east); rows grow downward (south); pi/2 toward row-1.

void expect_xy(const WindFrame& f, Cell source, Cell cell, double x, double y) {
  double gx, gy;
  f.coordinates(source, cell, &gx, &gy);
  EXPECT_NEAR(gx, x, 1e-12) << "cell (" << cell.row << ", " << cell.col << ")";
  EXPECT_NEAR(std::fabs(gy), std::fabs(y), 1e-12) << "cell (" << cell.row << ", " << cell.col << ")";
}

TEST(WindFrame, EastWind) {
  const WindFrame f(0.0);
  const Cell s{5, 5};
  expect_xy(f, s, {5, 5}, 0, 0);
  expect_xy(f, s, {5, 7}, 2, 0);   // east: downwind
  expect_xy(f, s, {5, 2}, -3, 0);  // west: upwind
  expect_xy(f, s, {3, 5}, 0, 2);   // north: crosswind
  expect_xy(f, s, {8, 6}, 1, 3);   // south-east
  double x, y;
  f.coordinates(s, {3, 5}, &x, &y);
  EXPECT_EQ(x, 0.0);  // sin(0) = 0 exactly: cells straight across the wind are at x = 0
}

TEST(WindFrame, NorthWind) {
  const WindFrame f(kPi / 2);
  const Cell s{5, 5};
  expect_xy(f, s, {3, 5}, 2, 0);   // row-1 is downwind
  expect_xy(f, s, {7, 5}, -2, 0);  // row+1 upwind
  expect_xy(f, s, {5, 8}, 0, 3);   // east is crosswind
  expect_xy(f, s, {4, 3}, 1, 2);
}

TEST(WindFrame, WestAndSouthWinds) {
  const Cell s{4, 4};
  expect_xy(WindFrame(kPi), s, {4, 1}, 3, 0);
  expect_xy(WindFrame(kPi), s, {4, 6}, -2, 0);
  expect_xy(WindFrame(kPi), s, {2, 4}, 0, 2);
  expect_xy(WindFrame(3 * kPi / 2), s, {6, 4}, 2, 0);  // south: row+1 downwind
  expect_xy(WindFrame(3 * kPi / 2), s, {2, 4}, -2, 0);
  expect_xy(WindFrame(3 * kPi / 2), s, {4, 5}, 0, 1);
}

TEST(WindFrame, DiagonalWind) {
  const Cell s{4, 4};
  const double r2 = std::sqrt(2.0);
  expect_xy(WindFrame(kPi / 4), s, {3, 5}, r2, 0);      // north-east downwind
  expect_xy(WindFrame(kPi / 4), s, {5, 3}, -r2, 0);     // south-west upwind
  expect_xy(WindFrame(kPi / 4), s, {3, 3}, 0, r2);      // north-west crosswind
  expect_xy(WindFrame(kPi / 4), s, {4, 6}, r2, r2);     // 2 east: x = y = 2 cos(pi/4)
  expect_xy(WindFrame(3 * kPi / 4), s, {3, 3}, r2, 0);  // north-west downwind
}

TEST(WindFrame, CrosswindSignsAreConsistent) {
  // The two sides of the plume get opposite y; y is a rotation, so x^2 + y^2 is the distance^2.
  plume::Rng rng(3);
  for (int i = 0; i < 1000; ++i) {
    const WindFrame f(rng.uniform() * plume_test::kTwoPi);
    const Cell s{rng.between(0, 20), rng.between(0, 20)};
    const Cell c{rng.between(0, 20), rng.between(0, 20)};
    const Cell mirror{2 * s.row - c.row, 2 * s.col - c.col};
    double x, y, mx, my;
    f.coordinates(s, c, &x, &y);
    f.coordinates(s, mirror, &mx, &my);
    const double d2 = std::pow(c.row - s.row, 2) + std::pow(c.col - s.col, 2);
    EXPECT_NEAR(x * x + y * y, d2, 1e-9);
    EXPECT_NEAR(mx, -x, 1e-12);
    EXPECT_NEAR(my, -y, 1e-12);
  }
  // Left of an east wind (north) and right of it (south) have opposite crosswind signs.
  double x1, y1, x2, y2;
  WindFrame(0.0).coordinates({5, 5}, {4, 5}, &x1, &y1);
  WindFrame(0.0).coordinates({5, 5}, {6, 5}, &x2, &y2);
  EXPECT_EQ(y1, -y2);
  EXPECT_NE(y1, 0.0);
}

// ---------------------------------------------------------------------------------------------
// PlumeField on a hand-built 7 x 7 map: source (3,1), east wind, one wall cell at (3,3).
//   . . . . . . .
//   . . . . . . .
//   . . . . . . .
//   . S . W . . .
//   . . . . . . .

class PlumeFieldHandBuilt : public ::testing::Test {
 protected:
  void SetUp() override {
    walls = WallMap::Zero(7, 7);
    walls(3, 3) = 1;
    field.set_episode(&walls, true, {3, 1}, 0.0);
  }
  WallMap walls;
  plume::PlumeField field{default_params(), 7, 7};
};

TEST_F(PlumeFieldHandBuilt, WallCellIsZero) { EXPECT_EQ(field.at({3, 3}), 0.0); }

TEST_F(PlumeFieldHandBuilt, DirectLine) {
  EXPECT_TRUE(field.airflow({3, 2}));
  // (3,2): x=1, y=0 -> 1.323333
  EXPECT_NEAR(field.at({3, 2}), 1.3233333333333333, kTol);
  // (2,4): the segment from (3,1) passes the corner (2.5, 2.5) between (3,2) and (2,3), not (3,3).
  EXPECT_TRUE(field.airflow({2, 4}));
  EXPECT_FALSE(field.around_edge({2, 4}));
  // x=3, y=1 -> 0.662584
  EXPECT_NEAR(field.at({2, 4}), 0.6625843972469916, kTol);
}

TEST_F(PlumeFieldHandBuilt, BehindTheWallAroundItsEdge) {
  // (3,4): blocked by (3,3); its free neighbour (2,4) has airflow -> A_o = 1.
  EXPECT_FALSE(field.airflow({3, 4}));
  EXPECT_TRUE(field.around_edge({3, 4}));
  // x=3, y=0: 0.91/2 + 1/15 = 0.521667
  EXPECT_NEAR(field.at({3, 4}), 0.5216666666666667, kTol);
}

TEST_F(PlumeFieldHandBuilt, DeepBehindTheWall) {
  // (3,5): blocked; neighbours (3,4), (2,5), (4,5) are blocked too (the segments to (2,5) and
  // (4,5) cross row boundary 2.5 / 3.5 at column 3, inside the wall); (3,6) blocked.
  EXPECT_FALSE(field.airflow({3, 5}));
  EXPECT_FALSE(field.airflow({2, 5}));
  EXPECT_FALSE(field.airflow({4, 5}));
  EXPECT_FALSE(field.around_edge({3, 5}));
  // x=4, y=0: only r_m = 1/(1.5*17) = 0.0392157
  EXPECT_NEAR(field.at({3, 5}), 0.0392156862745098, kTol);
  // (2,5) has the free neighbour (1,5), whose segment from (3,1) runs through (3,2), (2,2),
  // (2,3), (2,4), (1,4) (row boundary 2.5 crossed at column 2, mid-cell) and misses the wall.
  // So (2,5) is around the edge: x=4, y=1 -> r_x/2 = 0.84/2 = 0.42, r_m = 1/27 -> 0.457037
  EXPECT_TRUE(field.airflow({1, 5}));
  EXPECT_TRUE(field.around_edge({2, 5}));
  EXPECT_NEAR(field.at({2, 5}), 0.42 + 1.0 / 27.0, kTol);
}

TEST_F(PlumeFieldHandBuilt, UpwindIgnoresWalls) {
  // Upwind cells get r_m only, blocked or not: (3,0) is x=-1, y=0 -> 1/3
  EXPECT_NEAR(field.at({3, 0}), 0.3333333333333333, kTol);
}

TEST_F(PlumeFieldHandBuilt, NewEpisodeInvalidatesTheCache) {
  const double before = field.at({3, 4});
  walls(3, 3) = 0;  // same map object, now without the wall
  field.set_episode(&walls, false, {3, 1}, 0.0);
  EXPECT_NEAR(field.at({3, 4}), 0.91 + 1.0 / 15.0, kTol);  // A_b = 1 now: r_x r_y + r_m
  EXPECT_NE(field.at({3, 4}), before);
  EXPECT_EQ(field.source(), (Cell{3, 1}));
}

TEST_F(PlumeFieldHandBuilt, FieldMatchesAtAndReference) {
  const plume::Field f = field.field();
  const plume::Field ref = plume_test::reference_lambda_field(default_params(), walls, {3, 1}, 0.0);
  ASSERT_EQ(f.rows(), 7);
  ASSERT_EQ(f.cols(), 7);
  for (int r = 0; r < 7; ++r)
    for (int c = 0; c < 7; ++c) {
      EXPECT_EQ(f(r, c), field.at({r, c}));
      EXPECT_EQ(f(r, c), ref(r, c)) << r << "," << c;
    }
}

TEST(PlumeField, NoWallsMeansAirflowEverywhere) {
  WallMap walls = WallMap::Zero(5, 6);
  plume::PlumeField field(default_params(), 5, 6);
  field.set_episode(&walls, false, {2, 2}, 0.7);
  const WindFrame frame(0.7);
  for (int r = 0; r < 5; ++r)
    for (int c = 0; c < 6; ++c) {
      EXPECT_TRUE(field.airflow({r, c}));
      EXPECT_FALSE(field.around_edge({r, c}));
      double x, y;
      frame.coordinates({2, 2}, {r, c}, &x, &y);
      EXPECT_EQ(field.at({r, c}), expected_reading(default_params(), x, y, true, false));
    }
}

}  // namespace

// The plume's lengths are metres: a site at 0.5 m cells has, at every cell, the plume of the same
// point at 1 m cells (to the last bit here: halving and doubling are exact).
TEST(PlumeField, TheSamePlumeInMetresAtAnyCellSize) {
  PlumeParams fine = default_params();
  fine.cell_m = 0.5;
  WallMap walls10 = WallMap::Zero(10, 10), walls20 = WallMap::Zero(20, 20);
  walls10(5, 6) = 1;  // a wall of the same metres in both: 2 x 2 fine cells
  walls20.block(10, 12, 2, 2).setConstant(1);
  for (const double angle : {0.0, 0.3, 1.9, 4.4}) {
    plume::PlumeField coarse_field(default_params(), 10, 10), fine_field(fine, 20, 20);
    coarse_field.set_episode(&walls10, false, {2, 3}, angle);
    fine_field.set_episode(&walls20, false, {4, 6}, angle);
    for (int r = 0; r < 10; ++r)
      for (int c = 0; c < 10; ++c) EXPECT_EQ(fine_field.at({2 * r, 2 * c}), coarse_field.at({r, c})) << r << ", " << c;
    // Between the coarse cells the fine grid resolves the plume the coarse one cannot.
    EXPECT_GT(fine_field.at({4, 7}), 0.0);
  }
  // WindFrame's distances are metres.
  double x, y;
  WindFrame(0.0, 0.25).coordinates({0, 0}, {0, 8}, &x, &y);
  EXPECT_EQ(x, 2.0);
  EXPECT_EQ(y, 0.0);
}
