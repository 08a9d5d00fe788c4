// The dense engine both reference solvers run on (reference_solver.h), shared
// by src/layers/reference_upper.cc and src/layers/reference_lower.cc.
//
// Dense reference solvers for the two MPC layers (see reference_solver.h).
//
// Both problems are small (3 N_c or 2 N_c unknowns) and share one structure:
// a state recursion x(k+1) = phi(x(k), w(b(k))) driven by move-blocked inputs,
// b(k) = min(k, N_c - 1), and diagonal-weighted residuals of the states and
// the inputs. The state sensitivities P(k, j) = dx(k)/dw(j) obey
//   P(k+1, j) = (dphi/dx)_k P(k, j) + [j == b(k)] (dphi/dw)_k,
// which fills all of them in O(N_p N_c) small blocks, and the Gauss-Newton
// normal equations follow without forming the full Jacobian:
//   H = 2 sum_k P(k)^T diag(wsum_k) P(k) + input terms,
//   g = 2 sum_k P(k)^T lambda_k         + input terms,
// where, at step k, wsum_k is the sum of the diagonal weights of every state
// residual and lambda_k = sum of weight .* (wrapped) difference. The second-
// order term of the Hessian, S = sum_k mu(k+1) . d^2 phi_k, comes from the
// discrete adjoint mu(k) = 2 lambda_k + (dphi/dx)_k^T mu(k+1) in one backward
// sweep (UpperModel::SecondOrder, LowerModel::SecondOrder).
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "usvdmpc/layers/reference_solver.h"

namespace usvdmpc::internal::dense {

using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::VectorXd;

// ---------------------------------------------------------------------------
// Box-constrained Gauss-Newton / Levenberg-Marquardt engine with a Newton
// finish.
//
// A Model provides
//   int Size() const;
//   double Cost(const VectorXd& x);                             f = |r|^2
//   double Linearize(const VectorXd& x, VectorXd* g, MatrixXd* h, MatrixXd* s);
// returning f and filling g = grad f = 2 J^T r, the Gauss-Newton matrix
// h = 2 J^T J and the second-order term s = 2 sum_i r_i grad^2 r_i, so that
// h + s is the exact Hessian.
//
// Why the second-order term: these residuals do not vanish at the optimum
// (tracking, neighbour and assumed-trajectory terms pull apart), so plain
// Gauss-Newton converges only linearly, with a rate set by |s| / |h| that is
// close to 1 on hard instances; a relative-decrease stop then fires far from
// the optimum (projected gradients of 1e-6..1e-2 were measured). Each
// iteration therefore first tries the exact Newton step on the free set
// (taken when the reduced Hessian is positive definite and the line search
// accepts it) and falls back to the Levenberg-Marquardt ladder on h.

struct BoxWorkspace {
  VectorXd x, x_trial, x_expand, g, d, rhs, scale;
  MatrixXd h, s, a;
  Eigen::LDLT<MatrixXd> ldlt;
  std::vector<char> is_free;

  explicit BoxWorkspace(int n)
      : x(n), x_trial(n), x_expand(n), g(n), d(n), rhs(n), scale(n), h(n, n), s(n, n),
        a(n, n), ldlt(n), is_free(static_cast<size_t>(n), 1) {}
};

struct BoxResult {
  SolveStatus status = SolveStatus::kFailure;
  int iterations = 0;
  double cost = 0.0;
};

// True where x_i is held at a bound: at (or beyond) it, with the descent
// direction -g_i pointing out of the box.
inline bool HeldAtBound(double x, double g, double lo, double hi, double tol) {
  return (x <= lo + tol && g > 0.0) || (x >= hi - tol && g < 0.0);
}

// Infinity norm of the projected gradient; marks the free variables.
inline double ProjectedGradientNorm(const VectorXd& x, const VectorXd& g, const VectorXd& lo,
                             const VectorXd& hi, std::vector<char>* is_free) {
  double norm = 0.0;
  for (int i = 0; i < x.size(); ++i) {
    const bool held = HeldAtBound(x(i), g(i), lo(i), hi(i), 0.0);
    (*is_free)[static_cast<size_t>(i)] = held ? 0 : 1;
    if (!held) norm = std::max(norm, std::abs(g(i)));
  }
  return norm;
}

// Solves the reduced system (h [+ s] + mu diag(scale))_FF d_F = -g_F, d_A = 0,
// embedded in n x n (unit rows/columns for held variables) so that the
// factorization never changes size. False unless the reduced matrix is
// numerically positive definite.
inline bool ReducedStep(bool with_second_order, double mu, BoxWorkspace* ws) {
  const int n = static_cast<int>(ws->x.size());
  ws->a = ws->h;
  if (with_second_order) ws->a += ws->s;
  for (int i = 0; i < n; ++i) {
    if (ws->is_free[static_cast<size_t>(i)]) {
      ws->a(i, i) += mu * ws->scale(i);
      ws->rhs(i) = -ws->g(i);
    } else {
      // Any positive pivot gives d_i = 0; one of the problem's own scale
      // keeps the definiteness test below meaningful.
      ws->a.row(i).setZero();
      ws->a.col(i).setZero();
      ws->a(i, i) = ws->scale(i);
      ws->rhs(i) = 0.0;
    }
  }
  ws->ldlt.compute(ws->a);
  if (ws->ldlt.info() != Eigen::Success) return false;
  const auto& pivots = ws->ldlt.vectorD();
  if (!(pivots.minCoeff() > 1e-14 * pivots.cwiseAbs().maxCoeff())) return false;
  ws->d = ws->ldlt.solve(ws->rhs);
  return ws->d.allFinite();
}

enum class StepOutcome { kRejected, kAccepted, kFinal };

// Projected backtracking along ws->d: x(alpha) = P(x + alpha d), accepted when
// f(x(alpha)) <= f + c g^T (x(alpha) - x) with g^T (x(alpha) - x) < 0. When
// the quadratic model promises less than the relative-decrease tolerance
// (-g^T d / 2 for the exact minimizer of the model), the full step is the
// last one and the solve stops. The cost cannot judge that step any more
// (its change is at rounding level while the gradient is still ~1e-6), so it
// is taken unless it raises the cost by more than the tolerance: being a
// Newton step on an accurate model it squares the remaining error.
//
// With `expand` (steps of the Gauss-Newton fallback, taken where the exact
// Hessian is indefinite) a full step that is accepted is doubled while the
// cost keeps falling: near a saddle the Gauss-Newton curvature overstates the
// true one, and without this the iterate crawls away from it (the gradient
// grew by ~10% per iteration over ~100 iterations on one lower-layer case).
template <typename Model>
StepOutcome TryStep(Model* model, const VectorXd& lo, const VectorXd& hi, double f,
                    double relative_tolerance, bool undamped, bool expand,
                    BoxWorkspace* ws, double* f_trial, double* alpha_out) {
  constexpr double kArmijo = 1e-4;
  constexpr int kMaxHalvings = 12;
  constexpr int kMaxDoublings = 10;
  // Only an undamped step measures the distance to the optimum (a damped
  // one is short because of mu).
  const double predicted = -0.5 * ws->g.dot(ws->d);
  if (undamped && predicted <= relative_tolerance * std::abs(f)) {
    ws->x_trial = (ws->x + ws->d).cwiseMax(lo).cwiseMin(hi);
    *f_trial = model->Cost(ws->x_trial);
    if (!(*f_trial <= f + relative_tolerance * std::abs(f))) {
      ws->x_trial = ws->x;
      *f_trial = f;
    }
    *alpha_out = 1.0;
    return StepOutcome::kFinal;
  }
  double alpha = 1.0;
  for (int halving = 0; halving <= kMaxHalvings; ++halving, alpha *= 0.5) {
    ws->x_trial = (ws->x + alpha * ws->d).cwiseMax(lo).cwiseMin(hi);
    const double slope = ws->g.dot(ws->x_trial - ws->x);
    if (!(slope < 0.0)) continue;
    *f_trial = model->Cost(ws->x_trial);
    if (!(*f_trial <= f + kArmijo * slope)) continue;
    for (int doubling = 0; expand && halving == 0 && doubling < kMaxDoublings; ++doubling) {
      ws->x_expand = (ws->x + (2.0 * alpha) * ws->d).cwiseMax(lo).cwiseMin(hi);
      if (ws->x_expand == ws->x_trial) break;  // held by the box
      const double slope2 = ws->g.dot(ws->x_expand - ws->x);
      const double f2 = model->Cost(ws->x_expand);
      if (!(f2 < *f_trial && f2 <= f + kArmijo * slope2)) break;
      ws->x_trial.swap(ws->x_expand);
      *f_trial = f2;
      alpha *= 2.0;
    }
    *alpha_out = alpha;
    return StepOutcome::kAccepted;
  }
  return StepOutcome::kRejected;
}

template <typename Model>
BoxResult MinimizeBox(Model* model, const VectorXd& lo, const VectorXd& hi,
                      const ReferenceSolverSettings& settings, BoxWorkspace* ws) {
  // Damping ladder of the fallback: mu = 0 (Gauss-Newton) first, then
  // kMuFirst, growing tenfold per rejection. With Marquardt scaling D =
  // diag(h) a large mu gives d ~ -D^-1 g / mu, a diagonally scaled projected
  // gradient step, which is a descent direction for the box; beyond kMuMax
  // the step is below rounding and the iterate cannot be improved.
  constexpr double kMuFirst = 1e-6;
  constexpr double kMuMax = 1e12;
  constexpr double kRoundingDecrease = 8.0 * std::numeric_limits<double>::epsilon();
  constexpr double kStepTolerance = 1e-12;

  const int n = model->Size();
  BoxResult result;
  VectorXd& x = ws->x;
  x = x.cwiseMax(lo).cwiseMin(hi);
  double f = model->Linearize(x, &ws->g, &ws->h, &ws->s);
  result.cost = f;
  if (!std::isfinite(f) || !ws->g.allFinite()) return result;

  double mu = 0.0;
  result.status = SolveStatus::kNoConvergence;
  while (true) {
    const double pg = ProjectedGradientNorm(x, ws->g, lo, hi, &ws->is_free);
    if (pg < settings.projected_gradient_tolerance) {
      result.status = SolveStatus::kConverged;
      break;
    }
    if (result.iterations >= settings.max_iterations) break;

    // Marquardt scaling, floored so that a variable the cost does not see
    // still gets a finite, gradient-like step.
    const double floor = std::max(ws->h.diagonal().cwiseAbs().maxCoeff() * 1e-12, 1e-300);
    for (int i = 0; i < n; ++i) ws->scale(i) = std::max(ws->h(i, i), floor);

    double f_trial = f;
    double alpha = 0.0;
    StepOutcome outcome = StepOutcome::kRejected;
    if (ReducedStep(true, 0.0, ws)) {
      outcome = TryStep(model, lo, hi, f, settings.relative_decrease_tolerance, true, false,
                        ws, &f_trial, &alpha);
    }
    // A short step taken because of damping says nothing about optimality:
    // the relative-decrease stop applies to undamped steps only.
    bool undamped = true;
    bool stalled = false;
    while (outcome == StepOutcome::kRejected) {
      undamped = mu == 0.0;
      if (ReducedStep(false, mu, ws)) {
        outcome = TryStep(model, lo, hi, f, settings.relative_decrease_tolerance,
                          mu == 0.0, true, ws, &f_trial, &alpha);
      }
      if (outcome == StepOutcome::kAccepted && alpha >= 1.0) {
        mu = mu * 0.1 < kMuFirst ? 0.0 : mu * 0.1;
      } else if (outcome == StepOutcome::kRejected) {
        mu = mu == 0.0 ? kMuFirst : mu * 10.0;
        if (mu > kMuMax) {
          stalled = true;
          break;
        }
      }
    }
    // Steps too short to matter. An undamped (Newton or Gauss-Newton) step
    // below 1e-12 relative puts x that close to the stationary point of the
    // free variables: converged, as Ceres' parameter tolerance says. At
    // N_p 20 a cost of 1e-20 still has a gradient of ~1e-6 (the long
    // move-blocked tail makes |J| ~ 1e4), and without this rule the
    // iteration repeats 1e-18 steps until the cap. A damped step that
    // lowers the cost by no more than rounding (Armijo's slope term vanishes
    // next to f), or a damped step as short, is a stall (judged by the
    // projected gradient below).
    if (outcome == StepOutcome::kAccepted) {
      const bool short_step = (ws->x_trial - x).lpNorm<Eigen::Infinity>() <=
                              kStepTolerance * (1.0 + x.lpNorm<Eigen::Infinity>());
      if (short_step && undamped) {
        result.status = SolveStatus::kConverged;  // x stays: the step is below 1e-12
        break;
      }
      if (short_step || (!undamped && !(f - f_trial > kRoundingDecrease * f))) stalled = true;
    }
    if (stalled) {
      // No step lowers the cost: the iterate is optimal to working precision
      // if the projected gradient is at a rounding-level floor.
      result.status = pg <= 1e-6 * (1.0 + std::abs(f)) ? SolveStatus::kConverged
                                                        : SolveStatus::kNoConvergence;
      break;
    }

    ++result.iterations;
    const double decrease = f - f_trial;  // may be -rounding after a kFinal step
    x.swap(ws->x_trial);
    if (outcome == StepOutcome::kFinal ||
        (undamped && decrease <= settings.relative_decrease_tolerance * std::abs(f))) {
      // The last step: its cost is known, and linearizing there would only
      // be thrown away (a third of a typical lower solve's work).
      f = f_trial;
      result.status = SolveStatus::kConverged;
      break;
    }
    f = model->Linearize(x, &ws->g, &ws->h, &ws->s);
    if (!std::isfinite(f) || !ws->g.allFinite()) {
      result.status = SolveStatus::kFailure;
      break;
    }
  }
  result.cost = f;
  return result;
}

// Copies the upper triangle of a symmetric matrix into its lower triangle.
inline void MirrorUpper(MatrixXd* h) {
  for (int j = 0; j < h->cols(); ++j) {
    for (int i = j + 1; i < h->rows(); ++i) (*h)(i, j) = (*h)(j, i);
  }
}

// Gradient with the held components zeroed (the free-function helpers).
inline VectorXd ProjectGradient(const VectorXd& x, VectorXd g, const VectorXd& lo,
                         const VectorXd& hi, double tol) {
  for (int i = 0; i < x.size(); ++i) {
    if (HeldAtBound(x(i), g(i), lo(i), hi(i), tol)) g(i) = 0.0;
  }
  return g;
}

inline double MicrosecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace usvdmpc::internal::dense
