// A robot's search loop on plumeseek's space-aware infotaxis, fed by what the robot measures: the
// C++ twin of examples/robot_loop.py, reading the same log (examples/robot_log.txt): grid size,
// map ('#' wall, '.' free), measured wind angle, start cell, then "at ROW COL READING" per step
// and "found" once the source was reached; ';' starts a comment.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <plume/config.hpp>
#include <plume/policies.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

struct Step {
  plume::Cell cell;
  double reading;
};

std::vector<std::string> meaningful_lines(const char* path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(std::string("cannot read the log ") + path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);)
    if (!line.empty() && line[0] != ';') lines.push_back(line);
  return lines;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: robot_loop LOG\n");
    return 2;
  }
  try {
    const std::vector<std::string> lines = meaningful_lines(argv[1]);
    std::string word;
    plume::EnvConfig config;  // the robot's world: its grid and map; plumeseek's plume parameters
    std::istringstream(lines.at(0)) >> word >> config.height >> config.width;
    plume::WallMap walls = plume::WallMap::Zero(config.height, config.width);
    for (int r = 0; r < config.height; ++r)
      for (int c = 0; c < config.width; ++c) walls(r, c) = lines.at(1 + r).at(c) == '#' ? 1 : 0;
    double wind = 0.0;
    std::istringstream(lines.at(1 + config.height)) >> word >> wind;
    plume::Cell start{};
    std::istringstream(lines.at(2 + config.height)) >> word >> start.row >> start.col;
    std::vector<Step> steps;
    bool found = false;
    for (std::size_t i = 3 + static_cast<std::size_t>(config.height); i < lines.size(); ++i) {
      if (lines[i].rfind("found", 0) == 0) {
        found = true;
        break;
      }
      Step s{};
      std::istringstream(lines[i]) >> word >> s.cell.row >> s.cell.col >> s.reading;
      steps.push_back(s);
    }
    plume::ReadingSearcher searcher("space_aware_infotaxis");
    searcher.begin(config, walls, start, wind);
    const char* names[] = {"up", "down", "left", "right"};
    for (std::size_t k = 0; k < steps.size(); ++k) {
      const int move = searcher.next_move(steps[k].cell, steps[k].reading);
      std::printf("step %zu: at (%d, %d) read %g -> move %s, entropy %.3f bits\n", k, steps[k].cell.row, steps[k].cell.col,
                  steps[k].reading, names[move], searcher.entropy_bits());
      const plume::Cell next = plume::moved(steps[k].cell, move);
      if (k + 1 < steps.size() && !(steps[k + 1].cell == next)) {
        std::printf("the log's robot went elsewhere: a different searcher recorded it\n");
        return 1;
      }
    }
    std::printf(found ? "source reached\n" : "the episode ended\n");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "robot_loop: %s\n", e.what());
    return 2;
  }
}
