// Cells, moves, walls: breadth-first distances and straight-line visibility on the grid.
#pragma once

#include <cstdint>
#include <cstdlib>
#include <vector>

#include "plume/config.hpp"
#include "plume/export.hpp"

namespace plume {

struct Cell {
  int row = 0;
  int col = 0;
  friend bool operator==(Cell a, Cell b) { return a.row == b.row && a.col == b.col; }
  friend bool operator!=(Cell a, Cell b) { return !(a == b); }
};

inline int manhattan(Cell a, Cell b) { return std::abs(a.row - b.row) + std::abs(a.col - b.col); }

// Action order: up, down, left, right.
constexpr int kActionRow[kNumActions] = {-1, 1, 0, 0};
constexpr int kActionCol[kNumActions] = {0, 0, -1, 1};

inline Cell moved(Cell c, int action) { return {c.row + kActionRow[action], c.col + kActionCol[action]}; }

inline bool in_bounds(const WallMap& walls, Cell c) {
  return c.row >= 0 && c.col >= 0 && c.row < walls.rows() && c.col < walls.cols();
}

inline bool is_free(const WallMap& walls, Cell c) { return in_bounds(walls, c) && walls(c.row, c.col) == 0; }

constexpr int kUnreachable = -1;

// BFS distances (in moves through free cells) from `from` to every cell; kUnreachable where none.
// `from` itself must be free.
PLUME_API std::vector<int> bfs_distances(const WallMap& walls, Cell from);

// Whether the straight segment between the centres of a and b passes through the interior of a
// wall cell other than a and b themselves. A segment that only grazes a wall's corner is not
// blocked (it passes between two diagonal cells without entering either).
PLUME_API bool segment_blocked(const WallMap& walls, Cell a, Cell b);

}  // namespace plume
