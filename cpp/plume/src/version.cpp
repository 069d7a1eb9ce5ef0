#include "plume/version.hpp"

#include <Eigen/Core>

namespace plume {

std::string version() { return PLUMESEEK_VERSION; }

std::string build_info() {
  std::string eigen = "Eigen " + std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) + "." +
                      std::to_string(EIGEN_MINOR_VERSION);
#if defined(__clang__)
  return eigen + ", clang " + __clang_version__;
#elif defined(__GNUC__)
  return eigen + ", GCC " + __VERSION__;
#else
  return eigen;
#endif
}

}  // namespace plume
