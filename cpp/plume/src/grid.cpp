#include "plume/grid.hpp"

namespace plume {

std::vector<int> bfs_distances(const WallMap& walls, Cell from) {
  const int width = static_cast<int>(walls.cols());
  std::vector<int> distance(static_cast<std::size_t>(walls.size()), kUnreachable);
  std::vector<Cell> queue;
  queue.reserve(distance.size());
  distance[static_cast<std::size_t>(from.row * width + from.col)] = 0;
  queue.push_back(from);
  for (std::size_t head = 0; head < queue.size(); ++head) {
    const Cell c = queue[head];
    const int next_distance = distance[static_cast<std::size_t>(c.row * width + c.col)] + 1;
    for (int a = 0; a < kNumActions; ++a) {
      const Cell n = moved(c, a);
      if (!is_free(walls, n)) continue;
      int& d = distance[static_cast<std::size_t>(n.row * width + n.col)];
      if (d != kUnreachable) continue;
      d = next_distance;
      queue.push_back(n);
    }
  }
  return distance;
}

bool segment_blocked(const WallMap& walls, Cell a, Cell b) {
  // Exact integer traversal of the cells whose interior the segment crosses. With centres on
  // integer coordinates, the segment crosses the k-th row boundary at parameter
  // t = (2k + 1) / (2 |drow|) and the k-th column boundary at t = (2k + 1) / (2 |dcol|);
  // comparing (2k + 1) |dcol| with (2k + 1) |drow| orders the crossings without rounding.
  // Equal parameters mean the segment passes exactly through a cell corner: step diagonally.
  const int drow = b.row - a.row;
  const int dcol = b.col - a.col;
  const int adr = std::abs(drow);
  const int adc = std::abs(dcol);
  const int srow = drow > 0 ? 1 : -1;
  const int scol = dcol > 0 ? 1 : -1;
  int rows_crossed = 0;
  int cols_crossed = 0;
  Cell c = a;
  while (rows_crossed < adr || cols_crossed < adc) {
    const long long t_row = static_cast<long long>(2 * rows_crossed + 1) * adc;
    const long long t_col = static_cast<long long>(2 * cols_crossed + 1) * adr;
    const bool step_row = cols_crossed >= adc || (rows_crossed < adr && t_row <= t_col);
    const bool step_col = rows_crossed >= adr || (cols_crossed < adc && t_col <= t_row);
    if (step_row) {
      c.row += srow;
      ++rows_crossed;
    }
    if (step_col) {
      c.col += scol;
      ++cols_crossed;
    }
    if (c == b) return false;
    if (walls(c.row, c.col) != 0) return true;
  }
  return false;
}

}  // namespace plume
