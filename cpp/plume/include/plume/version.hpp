#pragma once

#include <string>

#include "plume/export.hpp"

namespace plume {

// The library's version (pyproject.toml's, written into the build by CMake) and what it was
// built with, for bug reports.
PLUME_API std::string version();
PLUME_API std::string build_info();  // e.g. "Eigen 3.4.0, GCC 12.2.0"

}  // namespace plume
