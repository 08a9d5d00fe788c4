// Internal helpers shared by the two Ceres layer problems.
#pragma once

#include <ceres/ceres.h>

#include <chrono>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "usvdmpc/base/geometry.h"
#include "usvdmpc/layers/limits.h"
#include "usvdmpc/layers/layer_types.h"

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

// Calls f.template operator()<NC>() for the runtime value nc in
// 1..kMaxControlHorizon; throws std::invalid_argument for any other (the
// constructors check their options first: this is the last guard against
// building a cost function of another size than the bounds).
template <int NC = 1, typename F>
auto DispatchControlHorizon(int nc, F&& f) {
  if constexpr (NC >= kMaxControlHorizon) {
    if (nc != NC) {
      throw std::invalid_argument("control horizon " + std::to_string(nc) + " not in 1.." +
                                  std::to_string(kMaxControlHorizon) + " (kMaxControlHorizon)");
    }
    return f.template operator()<NC>();
  } else {
    if (nc == NC) return f.template operator()<NC>();
    return DispatchControlHorizon<NC + 1>(nc, std::forward<F>(f));
  }
}

// Solver settings shared by both layers (SPEC §7: run to Ceres'
// convergence, function tolerance and iteration cap as given).
ceres::Solver::Options LayerSolverOptions(double function_tolerance, int max_iterations);

SolveStatus StatusOf(ceres::TerminationType termination);

inline double MicrosecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
}

// The `reference` backend's first try (either layer): the reference solver,
// if the layer has one, solves into *solution; true when it converged.
// Otherwise solution->fallback says whether it ran (Ceres then solves again,
// its iterations added to the reference solver's). `fault` may make the
// reference solve report no convergence (tests).
template <typename Reference, typename Problem, typename Solution>
bool SolvedByReference(Reference* reference,
                       const Problem& problem,
                       Solution* solution,
                       SolveFault fault) {
  solution->fallback = false;
  if (reference == nullptr) return false;
  reference->Solve(problem, solution);
  if (fault == SolveFault::kReferenceNoConvergence) {
    solution->status = SolveStatus::kNoConvergence;
  }
  solution->fallback = solution->status != SolveStatus::kConverged;
  return !solution->fallback;
}

// A Ceres problem with one parameter block x (n values) in a box
// lo <= x <= hi and one residual block, built once and solved many times
// with an outer active set.
//
// Why the active set: Ceres handles bounds by projecting each
// Levenberg-Marquardt step onto the box and judging the projected step
// against the decrease the unprojected step predicted. A coordinate held at a
// bound by a strong outward pull (the paper vessel's rudder: tau_eq,r is
// ~10^2 outside |tau_r| <= 1 whenever the command turns) dominates that
// prediction, so steps are rejected or accepted tiny and the solve ends on
// the function tolerance short of the optimum (bench/README.md). Holding
// such coordinates constant takes them out of the step; the first-order test
// at the result checks the guess:
//   A(x) = { i : x_i = lo_i and g_i > 0, or x_i = hi_i and g_i < 0 },
//   g = J(x)^T r(x).
// Pass k solves with A_k held (bounds kept on the rest); A_0 = A(warm
// start); the passes stop when A(x_k) = A_k, i.e. no held coordinate wants
// to move inward and none of the free ones is pinned outward.
//
// A pass also ends as soon as a free coordinate is pinned (at a bound, the
// gradient pointing out of the box: it would enter A) after a successful
// step (Arrival, an iteration callback); A is then decided again at that
// point and a new pass starts (at most kMaxArrivals times per solve). Left
// to run, Ceres keeps projecting its steps onto that bound, each realizing
// a smaller fraction of the decrease it predicted, and its trust region
// collapses (on a start-up upper problem at N_p 20: from 136 to 4e-6 over 50
// successful steps, 294 iterations in four passes; 87 with this rule).
//
// How a coordinate is held: Ceres sees the cost through HeldColumns, which
// zeroes the held coordinates' Jacobian columns. Their gradient is then zero
// and J^T J has an empty row and column next to Levenberg-Marquardt's
// positive diagonal, so the step leaves them exactly where they are, and the
// free coordinates' step is the one of the reduced problem. (A SubsetManifold
// did the same at the price of Ceres multiplying every Jacobian by the
// manifold's dense n x (n - held) plus-Jacobian: a third of the instructions
// of the N_p 20 upper solves.)
class BoxedProblem {
 public:
  // The held, pinned and fixed sets are bit masks of one uint64_t: at most
  // this many coordinates (the layers static_assert their largest problem
  // against it; the constructor checks the size it is given).
  static constexpr int kMaxVariables = std::numeric_limits<uint64_t>::digits;

  struct Result {
    ceres::TerminationType termination = ceres::FAILURE;
    int iterations = 0;  // Ceres steps (successful + unsuccessful), all passes
    int passes = 0;      // Ceres solves run
    int arrivals = 0;    // of them, cut short by a coordinate arriving at a bound
    double cost = 0.0;   // sum r^2 at x (no factor 1/2)
  };

  // Takes ownership of `cost`, which has one parameter block of n values;
  // every pass runs Ceres with `options` (plus the Arrival callback).
  BoxedProblem(ceres::CostFunction* cost,
               const std::vector<double>& lo,
               const std::vector<double>& hi,
               const ceres::Solver::Options& options);
  BoxedProblem(const BoxedProblem&) = delete;
  BoxedProblem& operator=(const BoxedProblem&) = delete;

  // The parameter vector: the caller writes the warm start, reads the result.
  double* x() { return x_.data(); }

  // Clamps x into the box and solves. Fills *result.
  void Solve(Result* result);

 private:
  // r, J and g = J^T r at x_; false if the evaluation fails or is not finite.
  bool Linearize();
  // Coordinate i at x is pinned for the gradient g: at a bound, with the
  // descent direction -g pointing out of the box.
  bool Pinned(int i, double x, double g) const;
  // Bit i set for each coordinate of A(x_) (uses g_), and for the fixed ones.
  uint64_t ActiveMask() const;
  bool AnyAtBound() const;

  class HeldColumns;

  // Ends a Ceres pass when a coordinate not held is pinned: at a bound with
  // the descent direction pointing out of the box.
  struct Arrival : ceres::IterationCallback {
    ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override;
    const BoxedProblem* owner = nullptr;
    bool enabled = true;
    bool fired = false;
  };

  int n_ = 0;
  int m_ = 0;
  std::vector<double> x_, lo_, hi_;
  std::vector<double> r_, jacobian_, g_;  // jacobian_ row-major m x n
  std::unique_ptr<ceres::CostFunction> cost_;  // the caller's (Linearize)
  Arrival arrival_;
  ceres::Solver::Options options_;  // the caller's, with arrival_
  std::unique_ptr<ceres::Problem> problem_;    // owns the HeldColumns view
  uint64_t held_ = 0;   // mask currently held constant (read by HeldColumns)
  // The free coordinates pinned at Ceres' latest Jacobian evaluation of this
  // pass (HeldColumns; 0 before the first).
  uint64_t pinned_ = 0;
  uint64_t fixed_ = 0;  // coordinates with lo == hi: always held
  ceres::Solver::Summary summary_;
};

}  // namespace usvdmpc::internal
