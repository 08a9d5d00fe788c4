#include "usvdmpc/mc/meta.h"

#include <cmath>

#include "usvdmpc/base/build_info.h"

namespace usvdmpc {

nlohmann::json MetaJson(const nlohmann::json& threads,
                        double wall_seconds,
                        const nlohmann::json& seed) {
  return {{"version", ProjectVersion()},
          {"git_commit", GitCommit()},
          {"compiler", CompilerId()},
          {"build_type", BuildType()},
          {"ceres_version", CeresVersion()},
          {"eigen_version", EigenVersion()},
          {"allocator", AllocatorName()},
          {"threads", threads},
          {"wall_seconds",
           std::isfinite(wall_seconds) ? nlohmann::json(wall_seconds) : nlohmann::json(nullptr)},
          {"seed", seed}};
}

}  // namespace usvdmpc
