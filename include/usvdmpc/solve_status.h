// How a layer solve ended (both layers, both backends).
#pragma once

namespace usvdmpc {

enum class SolveStatus {
  kConverged,      // the solver's convergence test passed
  kNoConvergence,  // iteration cap reached: the result is still used
  kFailure,        // failed or non-finite: the controller applies its fallback
};

const char* ToString(SolveStatus s);

// Test-only: a fault injected into one solve (TrialOptions::inject_solve).
// kFailure makes the solver report a failure; kNonFinite overwrites its
// result with NaN, which the solver's own finiteness check must catch.
// Either way the solver then applies its fallback, as on a real failure.
enum class InjectedFault { kNone, kFailure, kNonFinite };

}  // namespace usvdmpc
