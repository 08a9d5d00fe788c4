// Internal helpers shared by the two Ceres layer problems.
#pragma once

#include <chrono>
#include <utility>

#include <ceres/ceres.h>

#include "usvdmpc/geometry.h"
#include "usvdmpc/upper_layer.h"

namespace usvdmpc::internal {

inline double ScalarPart(double x) { return x; }
template <typename T, int N>
double ScalarPart(const ceres::Jet<T, N>& j) {
  return j.a;
}

// d wrapped to (-pi, pi]; the shift is a constant, so the derivative is 1.
template <typename T>
T WrappedDifference(const T& d) {
  const double a = ScalarPart(d);
  return d + (WrapAngle(a) - a);
}

// Largest control horizon with a compile-time sized Ceres cost function.
constexpr int kMaxControlHorizon = 20;

// Calls f.template operator()<NC>() for the runtime value nc in 1..kMax.
template <int NC = 1, typename F>
auto DispatchControlHorizon(int nc, F&& f) {
  if constexpr (NC >= kMaxControlHorizon) {
    return f.template operator()<NC>();
  } else {
    if (nc == NC) return f.template operator()<NC>();
    return DispatchControlHorizon<NC + 1>(nc, std::forward<F>(f));
  }
}

// Solver settings shared by both layers (SPEC §7: run to convergence).
inline ceres::Solver::Options LayerSolverOptions(double function_tolerance, int max_iterations) {
  ceres::Solver::Options o;
  o.minimizer_type = ceres::TRUST_REGION;
  o.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  o.linear_solver_type = ceres::DENSE_QR;
  o.function_tolerance = function_tolerance;
  o.max_num_iterations = max_iterations;
  o.num_threads = 1;
  o.logging_type = ceres::SILENT;
  o.minimizer_progress_to_stdout = false;
  return o;
}

inline SolveStatus StatusOf(const ceres::Solver::Summary& s) {
  switch (s.termination_type) {
    case ceres::CONVERGENCE:
      return SolveStatus::kConverged;
    case ceres::NO_CONVERGENCE:
      return SolveStatus::kNoConvergence;
    default:
      return SolveStatus::kFailure;
  }
}

inline double MicrosecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace usvdmpc::internal
