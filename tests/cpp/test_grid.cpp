// Grid helpers: moves, BFS distances, and straight-line visibility through walls.
#include <gtest/gtest.h>

#include "plume/grid.hpp"
#include "test_support.hpp"

namespace {

using plume::Cell;
using plume::segment_blocked;
using plume::WallMap;
using plume_test::walls_from;

TEST(Grid, MovesFollowTheActionOrder) {
  const Cell c{4, 7};
  EXPECT_EQ(plume::moved(c, 0), (Cell{3, 7}));  // up: row-1
  EXPECT_EQ(plume::moved(c, 1), (Cell{5, 7}));  // down: row+1
  EXPECT_EQ(plume::moved(c, 2), (Cell{4, 6}));  // left: col-1
  EXPECT_EQ(plume::moved(c, 3), (Cell{4, 8}));  // right: col+1
  EXPECT_EQ(plume::manhattan({1, 2}, {4, 0}), 5);
  EXPECT_EQ(plume::manhattan({4, 0}, {1, 2}), 5);
}

TEST(Grid, BoundsAndFreeCells) {
  WallMap w = WallMap::Zero(3, 4);
  w(1, 2) = 1;
  EXPECT_TRUE(plume::in_bounds(w, {0, 0}));
  EXPECT_TRUE(plume::in_bounds(w, {2, 3}));
  EXPECT_FALSE(plume::in_bounds(w, {3, 0}));
  EXPECT_FALSE(plume::in_bounds(w, {0, 4}));
  EXPECT_FALSE(plume::in_bounds(w, {-1, 0}));
  EXPECT_FALSE(plume::in_bounds(w, {0, -1}));
  EXPECT_TRUE(plume::is_free(w, {1, 1}));
  EXPECT_FALSE(plume::is_free(w, {1, 2}));
  EXPECT_FALSE(plume::is_free(w, {-1, 2}));
}

TEST(Grid, BfsDistancesAroundAWall) {
  // S at (0,0); a wall column blocks the direct way to (0,2).
  const WallMap w = walls_from({{0, 1, 0}, {0, 1, 0}, {0, 0, 0}});
  const std::vector<int> d = plume::bfs_distances(w, {0, 0});
  const std::vector<int> expected = {0, -1, 6, 1, -1, 5, 2, 3, 4};
  EXPECT_EQ(d, expected);
}

TEST(Grid, BfsDistancesUnreachableRegion) {
  const WallMap w = walls_from({{0, 1, 0, 0}, {1, 0, 1, 0}, {0, 1, 0, 0}});
  const std::vector<int> d = plume::bfs_distances(w, {0, 2});
  EXPECT_EQ(d[0], plume::kUnreachable);          // (0,0) enclosed
  EXPECT_EQ(d[1 * 4 + 1], plume::kUnreachable);  // (1,1) enclosed
  EXPECT_EQ(d[2 * 4 + 0], plume::kUnreachable);
  EXPECT_EQ(d[0 * 4 + 2], 0);
  EXPECT_EQ(d[1 * 4 + 3], 2);  // (0,2)->(0,3)->(1,3)
  EXPECT_EQ(d[2 * 4 + 2], 4);  // ...->(2,3)->(2,2)
}

TEST(Grid, BfsMatchesManhattanWithoutWalls) {
  const WallMap w = WallMap::Zero(6, 9);
  const Cell from{2, 5};
  const std::vector<int> d = plume::bfs_distances(w, from);
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 9; ++c) EXPECT_EQ(d[r * 9 + c], plume::manhattan(from, {r, c}));
}

// ---------------------------------------------------------------------------------------------
// segment_blocked

TEST(SegmentBlocked, WallBetweenTwoCellsBlocks) {
  WallMap w = WallMap::Zero(5, 5);
  w(2, 2) = 1;
  EXPECT_TRUE(segment_blocked(w, {2, 0}, {2, 4}));  // horizontal through the wall
  EXPECT_TRUE(segment_blocked(w, {0, 2}, {4, 2}));  // vertical through the wall
  EXPECT_TRUE(segment_blocked(w, {2, 1}, {2, 3}));
  EXPECT_FALSE(segment_blocked(w, {1, 0}, {1, 4}));  // the row above
  EXPECT_FALSE(segment_blocked(w, {0, 3}, {4, 3}));  // the column right of it
  EXPECT_TRUE(segment_blocked(w, {1, 1}, {3, 3}));   // diagonal through its centre
  EXPECT_TRUE(segment_blocked(w, {0, 0}, {4, 4}));
  EXPECT_TRUE(segment_blocked(w, {3, 1}, {1, 3}));  // the other diagonal
}

TEST(SegmentBlocked, EndpointsNeverCount) {
  WallMap w = WallMap::Zero(4, 4);
  w(1, 1) = 1;
  w(1, 3) = 1;
  EXPECT_FALSE(segment_blocked(w, {1, 1}, {1, 3}));  // wall to wall through the free (1,2)
  EXPECT_FALSE(segment_blocked(w, {1, 1}, {1, 2}));
  EXPECT_FALSE(segment_blocked(w, {1, 2}, {1, 1}));
  EXPECT_FALSE(segment_blocked(w, {1, 1}, {1, 1}));
  EXPECT_FALSE(segment_blocked(w, {0, 0}, {1, 1}));
  EXPECT_FALSE(segment_blocked(w, {3, 3}, {1, 1}));  // through (2,2) only
  w(2, 2) = 1;
  EXPECT_TRUE(segment_blocked(w, {3, 3}, {1, 1}));
  EXPECT_TRUE(segment_blocked(w, {1, 1}, {3, 3}));
}

TEST(SegmentBlocked, NeighboursAreNeverBlocked) {
  plume::Rng rng(11);
  const WallMap w = plume_test::random_walls(rng, 6, 6, 0.9);
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c)
      for (int a = 0; a < plume::kNumActions; ++a) {
        const Cell n = plume::moved({r, c}, a);
        if (plume::in_bounds(w, n)) {
          EXPECT_FALSE(segment_blocked(w, {r, c}, n));
        }
      }
}

TEST(SegmentBlocked, CornerGrazingIsNotBlocked) {
  // From (0,0) to (1,1) the segment touches only the corner shared with (0,1) and (1,0).
  const WallMap w = walls_from({{0, 1, 0}, {1, 0, 1}, {0, 1, 0}});
  EXPECT_FALSE(segment_blocked(w, {0, 0}, {1, 1}));
  EXPECT_FALSE(segment_blocked(w, {1, 1}, {0, 0}));
  EXPECT_FALSE(segment_blocked(w, {2, 0}, {1, 1}));
  // (0,0) to (2,2) passes corners and the centre of (1,1), which is free here.
  EXPECT_FALSE(segment_blocked(w, {0, 0}, {2, 2}));
  EXPECT_FALSE(segment_blocked(w, {0, 2}, {2, 0}));
  // (0,0) to (2,2) with (1,1) a wall: blocked.
  const WallMap w2 = walls_from({{0, 0, 0}, {0, 1, 0}, {0, 0, 0}});
  EXPECT_TRUE(segment_blocked(w2, {0, 0}, {2, 2}));
  EXPECT_TRUE(segment_blocked(w2, {2, 2}, {0, 0}));
}

TEST(SegmentBlocked, SlopedSegmentCrossingTwoCellsOfARow) {
  // (0,0)->(2,1) runs through (1,0) and (1,1) (it crosses the column boundary at the centre
  // row 1) but through neither (0,1) nor (2,0).
  WallMap w = WallMap::Zero(3, 3);
  for (const Cell wall : {Cell{0, 1}, Cell{2, 0}, Cell{0, 2}, Cell{2, 2}, Cell{1, 2}}) {
    w.setZero();
    w(wall.row, wall.col) = 1;
    EXPECT_FALSE(segment_blocked(w, {0, 0}, {2, 1})) << wall.row << "," << wall.col;
  }
  for (const Cell wall : {Cell{1, 0}, Cell{1, 1}}) {
    w.setZero();
    w(wall.row, wall.col) = 1;
    EXPECT_TRUE(segment_blocked(w, {0, 0}, {2, 1})) << wall.row << "," << wall.col;
    EXPECT_TRUE(segment_blocked(w, {2, 1}, {0, 0})) << wall.row << "," << wall.col;
  }
}

TEST(SegmentBlocked, ShallowSegment) {
  // (0,0)->(1,4): row boundary 0.5 crossed at column 2 (centre), so it passes (0,1), (0,2),
  // (1,2), (1,3); not (0,3), not (1,1).
  WallMap w = WallMap::Zero(2, 5);
  for (const Cell wall : {Cell{0, 1}, Cell{0, 2}, Cell{1, 2}, Cell{1, 3}}) {
    w.setZero();
    w(wall.row, wall.col) = 1;
    EXPECT_TRUE(segment_blocked(w, {0, 0}, {1, 4})) << wall.row << "," << wall.col;
  }
  for (const Cell wall : {Cell{0, 3}, Cell{1, 1}, Cell{1, 0}, Cell{0, 4}}) {
    w.setZero();
    w(wall.row, wall.col) = 1;
    EXPECT_FALSE(segment_blocked(w, {0, 0}, {1, 4})) << wall.row << "," << wall.col;
  }
  // (0,0)->(1,3): row boundary at column 1.5, a corner: passes (0,1) and (1,2) only.
  WallMap v = WallMap::Zero(2, 4);
  v(1, 1) = 1;
  v(0, 2) = 1;
  EXPECT_FALSE(segment_blocked(v, {0, 0}, {1, 3}));
  v(0, 1) = 1;
  EXPECT_TRUE(segment_blocked(v, {0, 0}, {1, 3}));
}

TEST(SegmentBlocked, MatchesExactGeometryOnRandomMaps) {
  plume::Rng rng(2024);
  int blocked = 0, open = 0;
  for (int map = 0; map < 12; ++map) {
    const int h = rng.between(3, 9), w = rng.between(3, 9);
    const WallMap walls = plume_test::random_walls(rng, h, w, 0.1 + 0.05 * map);
    for (int i = 0; i < h * w; ++i)
      for (int j = 0; j < h * w; ++j) {
        const Cell a{i / w, i % w}, b{j / w, j % w};
        const bool got = segment_blocked(walls, a, b);
        ASSERT_EQ(got, plume_test::reference_segment_blocked(walls, a, b))
            << "map " << map << " (" << a.row << "," << a.col << ")->(" << b.row << "," << b.col << ")";
        (got ? blocked : open)++;
      }
  }
  EXPECT_GT(blocked, 1000);
  EXPECT_GT(open, 1000);
}

TEST(SegmentBlocked, SymmetricOnRandomMaps) {
  plume::Rng rng(99);
  for (int map = 0; map < 20; ++map) {
    const WallMap walls = plume_test::random_walls(rng, 10, 10, 0.3);
    for (int i = 0; i < 100; ++i)
      for (int j = i + 1; j < 100; ++j) {
        const Cell a{i / 10, i % 10}, b{j / 10, j % 10};
        ASSERT_EQ(segment_blocked(walls, a, b), segment_blocked(walls, b, a));
      }
  }
}

TEST(SegmentBlocked, LongSegmentsOnTheLargestGrid) {
  WallMap w = WallMap::Zero(128, 128);
  EXPECT_FALSE(segment_blocked(w, {0, 0}, {127, 127}));
  EXPECT_FALSE(segment_blocked(w, {127, 0}, {0, 126}));
  w(64, 64) = 1;
  EXPECT_TRUE(segment_blocked(w, {0, 0}, {127, 127}));  // through the centre of (64,64)
  EXPECT_TRUE(segment_blocked(w, {127, 127}, {0, 0}));
  EXPECT_FALSE(segment_blocked(w, {0, 1}, {126, 127}));  // the parallel diagonal: corners only
  EXPECT_TRUE(segment_blocked(w, {64, 0}, {64, 127}));
  EXPECT_FALSE(segment_blocked(w, {63, 0}, {63, 127}));
  // A few long random segments against the exact reference.
  plume::Rng rng(5);
  for (int i = 0; i < 40; ++i) w(rng.between(0, 127), rng.between(0, 127)) = 1;
  for (int i = 0; i < 150; ++i) {
    const Cell a{rng.between(0, 127), rng.between(0, 127)}, b{rng.between(0, 127), rng.between(0, 127)};
    ASSERT_EQ(segment_blocked(w, a, b), plume_test::reference_segment_blocked(w, a, b));
  }
}

}  // namespace
