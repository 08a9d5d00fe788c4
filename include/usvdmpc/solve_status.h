// How a layer solve ended (both layers, both backends).
#pragma once

namespace usvdmpc {

enum class SolveStatus {
  kConverged,      // the solver's convergence test passed
  kNoConvergence,  // iteration cap reached: the result is still used
  kFailure,        // failed or non-finite: the controller applies its fallback
};

const char* ToString(SolveStatus s);

}  // namespace usvdmpc
