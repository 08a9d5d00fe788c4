#include "usvdmpc/base/build_info.h"

#include <dlfcn.h>

#include <ceres/version.h>
#include <Eigen/Core>

namespace usvdmpc {

std::string CeresVersion() { return CERES_VERSION_STRING; }

std::string EigenVersion() {
  return std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) + "." +
         std::to_string(EIGEN_MINOR_VERSION);
}

const char* AllocatorName() {
  // jemalloc exports mallctl; glibc's malloc has no such symbol.
  return dlsym(RTLD_DEFAULT, "mallctl") != nullptr ? "jemalloc" : "glibc";
}

}  // namespace usvdmpc
