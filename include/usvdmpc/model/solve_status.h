// How a layer solve ended (both layers, both backends).
#pragma once

namespace usvdmpc {

enum class SolveStatus {
  kConverged,      // the solver's convergence test passed
  kNoConvergence,  // iteration cap reached: the result is still used
  kFailure,        // failed or non-finite: the controller applies its fallback
};

const char* ToString(SolveStatus s);

// Which solver a layer runs (scenario `upper.solver`, `lower.solver`):
// Ceres (the default), or the problem-specific dense solver of
// reference_solver.h with Ceres as its fallback: a reference solve that does
// not converge is solved again by Ceres from the same warm start, and the
// solution says so (`fallback`).
enum class SolverBackend { kCeres, kReference };

const char* ToString(SolverBackend b);

// Test-only: a fault injected into one solve (TrialOptions::inject_solve).
// kFailure makes the solver report a failure; kNonFinite overwrites its
// result with NaN, which the solver's own finiteness check must catch.
// Either way the solver then applies its fallback, as on a real failure.
// kReferenceNoConvergence makes the `reference` backend's solve report that
// it did not converge, so that Ceres solves the problem again (no effect on
// the Ceres backend).
enum class InjectedFault { kNone, kFailure, kNonFinite, kReferenceNoConvergence };

}  // namespace usvdmpc
