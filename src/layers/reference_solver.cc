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
#include "usvdmpc/layers/reference_solver.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include <Eigen/Cholesky>

#include "usvdmpc/base/geometry.h"
#include "usvdmpc/model/kinematics.h"

namespace usvdmpc {
namespace {

using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::VectorXd;
using Matrix32d = Eigen::Matrix<double, 3, 2>;

// z - target with the heading component wrapped to (-pi, pi]; the wrap is
// piecewise a constant shift, so d/dz of the difference is the identity.
Vector3d PoseDifference(const Vector3d& z, const Vector3d& target) {
  Vector3d e = z - target;
  e(2) = WrapAngle(e(2));
  return e;
}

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
bool HeldAtBound(double x, double g, double lo, double hi, double tol) {
  return (x <= lo + tol && g > 0.0) || (x >= hi - tol && g < 0.0);
}

// Infinity norm of the projected gradient; marks the free variables.
double ProjectedGradientNorm(const VectorXd& x, const VectorXd& g, const VectorXd& lo,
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
bool ReducedStep(bool with_second_order, double mu, BoxWorkspace* ws) {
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
void MirrorUpper(MatrixXd* h) {
  for (int j = 0; j < h->cols(); ++j) {
    for (int i = j + 1; i < h->rows(); ++i) (*h)(i, j) = (*h)(j, i);
  }
}

// Gradient with the held components zeroed (the free-function helpers).
VectorXd ProjectGradient(const VectorXd& x, VectorXd g, const VectorXd& lo,
                         const VectorXd& hi, double tol) {
  for (int i = 0; i < x.size(); ++i) {
    if (HeldAtBound(x(i), g(i), lo(i), hi(i), tol)) g(i) = 0.0;
  }
  return g;
}

// ---------------------------------------------------------------------------
// Upper layer model.

class UpperModel {
 public:
  explicit UpperModel(const UpperLayerOptions& options) : options_(options) {
    if (options.np < 1 || options.nc < 1) {
      throw std::invalid_argument("upper reference solver: np and nc must be >= 1");
    }
    np_ = options.np;
    nc_ = options.nc;
    z_.resize(np_ + 1);
    cos_.resize(np_);
    sin_.resize(np_);
    sens_.assign(static_cast<size_t>(np_ + 1) * nc_, Matrix3d::Zero());
    lambda_.resize(np_ + 1);
    wsum_.resize(np_ + 1);
    sqrt_r_ = options.R.cwiseSqrt();
    sqrt_q_ = options.Q.cwiseSqrt();
    sqrt_f_ = options.F.cwiseSqrt();
    sqrt_g_ = options.G.cwiseSqrt();
    sqrt_t_ = options.terminal.cwiseSqrt();
  }

  int Size() const { return 3 * nc_; }
  int Block(int k) const { return std::min(k, nc_ - 1); }
  const UpperLayerOptions& options() const { return options_; }
  const std::vector<Vector3d>& trajectory() const { return z_; }

  void Bind(const UpperLayerProblem* problem) {
    const size_t need = static_cast<size_t>(np_) + 1;
    if (problem->z_des.size() < need) {
      throw std::invalid_argument("upper reference solver: z_des needs np + 1 entries");
    }
    if (problem->use_assumed && problem->z_assumed.size() < need) {
      throw std::invalid_argument("upper reference solver: z_assumed needs np + 1 entries");
    }
    for (const UpperNeighbour& nb : problem->neighbours) {
      if (nb.trajectory.size() < need) {
        throw std::invalid_argument(
            "upper reference solver: neighbour trajectory needs np + 1 entries");
      }
    }
    problem_ = problem;
  }

  double Cost(const VectorXd& x) {
    Rollout(x, false);
    return StateAndInputCost(x);
  }

  double Linearize(const VectorXd& x, VectorXd* g, MatrixXd* h, MatrixXd* s) {
    Rollout(x, true);
    const double f = StateAndInputCost(x);
    g->setZero();
    h->setZero();
    SecondOrder(x, s);
    // Input residuals sqrt(R)(u(b(k)) - v_des): gradient 2 R (u - v_des),
    // Gauss-Newton block 2 R on the diagonal, once per k mapped to b(k).
    for (int k = 0; k < np_; ++k) {
      const int b = Block(k);
      g->segment<3>(3 * b) +=
          2.0 * options_.R.cwiseProduct(x.segment<3>(3 * b) - problem_->v_des);
      h->diagonal().segment<3>(3 * b) += 2.0 * options_.R;
    }
    // State residuals at k = 1..Np depend on u(0..b(k-1)).
    for (int k = 1; k <= np_; ++k) {
      const int last = Block(k - 1);
      for (int i = 0; i <= last; ++i) {
        const Matrix3d& pi = Sens(k, i);
        g->segment<3>(3 * i) += 2.0 * pi.transpose() * lambda_[k];
        const Matrix3d wpi = wsum_[k].asDiagonal() * pi;
        for (int j = i; j <= last; ++j) {
          h->block<3, 3>(3 * i, 3 * j) += 2.0 * wpi.transpose() * Sens(k, j);
        }
      }
    }
    // Rate residuals sqrt(W_D)(u(j) - u(j-1)), u(-1) = u_prev: gradient
    // 2 W_D d_j on j and -2 W_D d_j on j - 1; blocks +2 W_D on both
    // diagonals, -2 W_D between them (the upper triangle; mirrored below).
    if (options_.has_rate_term()) {
      for (int j = 0; j < nc_; ++j) {
        const Vector3d d = x.segment<3>(3 * j) - (j == 0 ? problem_->u_prev : Vector3d(x.segment<3>(3 * (j - 1))));
        g->segment<3>(3 * j) += 2.0 * options_.rate.cwiseProduct(d);
        h->diagonal().segment<3>(3 * j) += 2.0 * options_.rate;
        if (j == 0) continue;
        g->segment<3>(3 * (j - 1)) -= 2.0 * options_.rate.cwiseProduct(d);
        h->diagonal().segment<3>(3 * (j - 1)) += 2.0 * options_.rate;
        for (int a = 0; a < 3; ++a) (*h)(3 * (j - 1) + a, 3 * j + a) -= 2.0 * options_.rate[a];
      }
    }
    MirrorUpper(h);
    return f;
  }

  // Stacked residuals and Jacobian in the layout of reference_solver.h.
  void Residuals(const VectorXd& x, VectorXd* r, MatrixXd* jac) {
    const bool with_jac = jac != nullptr;
    Rollout(x, with_jac);
    const int nn = static_cast<int>(problem_->neighbours.size());
    const int rows = 3 * (np_ + np_ * (1 + (problem_->use_assumed ? 1 : 0) + nn) + 1) +
                     (options_.has_rate_term() ? 3 * nc_ : 0);
    r->resize(rows);
    if (with_jac) jac->setZero(rows, Size());
    int row = 0;
    for (int k = 0; k < np_; ++k) {
      const int b = Block(k);
      r->segment<3>(row) = sqrt_r_.cwiseProduct(x.segment<3>(3 * b) - problem_->v_des);
      if (with_jac) jac->block<3, 3>(row, 3 * b) = sqrt_r_.asDiagonal();
      row += 3;
    }
    // One state block: sqrt(W) (z(k) - target) and its row block.
    auto state_block = [&](int k, const Vector3d& sqrt_w, const Vector3d& target) {
      r->segment<3>(row) = sqrt_w.cwiseProduct(PoseDifference(z_[k], target));
      if (with_jac) {
        for (int j = 0; j <= Block(k - 1); ++j) {
          jac->block<3, 3>(row, 3 * j) = sqrt_w.asDiagonal() * Sens(k, j);
        }
      }
      row += 3;
    };
    for (int k = 1; k <= np_; ++k) {
      state_block(k, sqrt_q_, problem_->z_des[k]);
      if (problem_->use_assumed) state_block(k, sqrt_f_, problem_->z_assumed[k]);
      for (const UpperNeighbour& nb : problem_->neighbours) {
        state_block(k, sqrt_g_, NeighbourTarget(nb, k));
      }
    }
    state_block(np_, sqrt_t_, problem_->z_des[np_]);
    if (options_.has_rate_term()) {
      const Vector3d sqrt_d = options_.rate.cwiseSqrt();
      for (int j = 0; j < nc_; ++j) {
        const Vector3d prev = j == 0 ? problem_->u_prev : Vector3d(x.segment<3>(3 * (j - 1)));
        r->segment<3>(row) = sqrt_d.cwiseProduct(x.segment<3>(3 * j) - prev);
        if (with_jac) {
          jac->block<3, 3>(row, 3 * j) = sqrt_d.asDiagonal();
          if (j > 0) jac->block<3, 3>(row, 3 * (j - 1)) = -sqrt_d.asDiagonal().toDenseMatrix();
        }
        row += 3;
      }
    }
  }

  double TerminalResidual() const {
    return sqrt_t_.cwiseProduct(PoseDifference(z_[np_], problem_->z_des[np_])).norm();
  }

 private:
  Matrix3d& Sens(int k, int j) { return sens_[static_cast<size_t>(k) * nc_ + j]; }

  static Vector3d NeighbourTarget(const UpperNeighbour& nb, int k) {
    Vector3d t = nb.trajectory[k];
    t.head<2>() += nb.offset_difference;
    return t;
  }

  // s = sum_k mu(k+1) . d^2 phi_k, the second-order term of the Hessian by
  // the discrete adjoint of the state recursion (valid for any chain of maps
  // z(k+1) = phi_k(z(k), u(b(k)))):
  //   mu(Np) = 2 lambda(Np),  mu(k) = 2 lambda(k) + A_k^T mu(k+1),
  // with A_k = I + a_k e_3^T, and step k contributes G_k^T W_k G_k, W_k the
  // Hessian of mu(k+1) . phi_k in (z(k), u) and G_k = d(z(k), u(b(k)))/dx.
  // phi depends nonlinearly only on (psi, u, v): with c, s of psi(k),
  //   d2/dpsi2   mu.phi = T [mu_x (-c u + s v) + mu_y (-s u - c v)]
  //   d2/dpsi du mu.phi = T (-mu_x s + mu_y c)
  //   d2/dpsi dv mu.phi = T (-mu_x c - mu_y s)
  // and dpsi(k)/dx is nonzero only at the yaw-rate inputs. Step 0 adds
  // nothing (z(0) is fixed, W_uu = 0); frozen heading is affine: s = 0.
  void SecondOrder(const VectorXd& x, MatrixXd* s) {
    s->setZero();
    if (options_.frozen_heading) return;
    const double t = options_.dt_s;
    Vector3d mu = 2.0 * lambda_[np_];
    for (int k = np_ - 1; k >= 1; --k) {
      const int b = Block(k);
      const double c = cos_[k], sn = sin_[k];
      const double u = x(3 * b), v = x(3 * b + 1);
      const double w_pp = t * (mu(0) * (-c * u + sn * v) + mu(1) * (-sn * u - c * v));
      const double w_pu = t * (-mu(0) * sn + mu(1) * c);
      const double w_pv = t * (-mu(0) * c - mu(1) * sn);
      // dpsi(k)/dr(j) = Sens(k, j)(2, 2), for j <= b(k - 1).
      const int last = Block(k - 1);
      for (int i = 0; i <= last; ++i) {
        const double qi = Sens(k, i)(2, 2);
        if (qi == 0.0) continue;
        for (int j = 0; j <= last; ++j) {
          (*s)(3 * i + 2, 3 * j + 2) += w_pp * qi * Sens(k, j)(2, 2);
        }
        (*s)(3 * i + 2, 3 * b) += w_pu * qi;
        (*s)(3 * b, 3 * i + 2) += w_pu * qi;
        (*s)(3 * i + 2, 3 * b + 1) += w_pv * qi;
        (*s)(3 * b + 1, 3 * i + 2) += w_pv * qi;
      }
      // mu(k) = 2 lambda(k) + mu(k+1) + e_3 (a_k . mu(k+1)).
      const double a0 = t * (-sn * u - c * v), a1 = t * (c * u - sn * v);
      const double feed = a0 * mu(0) + a1 * mu(1);
      mu += 2.0 * lambda_[k];
      mu(2) += feed;
    }
  }

  // z(k+1) = z(k) + T R(psi_rot(k)) u(b(k)) + (d_hat, 0), psi_rot(k) = psi(k)
  // (nonlinear) or psi(0) (frozen heading). With a = d(R u)/dpsi =
  // (-s u - c v, c u - s v, 0) the state transition is dz(k+1)/dz(k) =
  // I + T a e_3^T (identity when frozen) and dz(k+1)/du(b(k)) = T R(psi_rot).
  void Rollout(const VectorXd& x, bool sensitivities) {
    const double t = options_.dt_s;
    z_[0] = problem_->z0;
    if (sensitivities) {
      for (int j = 0; j < nc_; ++j) Sens(0, j).setZero();
    }
    for (int k = 0; k < np_; ++k) {
      const int b = Block(k);
      const Vector3d u = x.segment<3>(3 * b);
      const double psi = options_.frozen_heading ? problem_->z0(2) : z_[k](2);
      const double c = std::cos(psi), s = std::sin(psi);
      cos_[k] = c;
      sin_[k] = s;
      z_[k + 1] = z_[k];
      KinematicStep(c, s, u(0), u(1), u(2), t, problem_->d_hat, &z_[k + 1](0), &z_[k + 1](1),
                    &z_[k + 1](2));
      if (!sensitivities) continue;
      const double a0 = options_.frozen_heading ? 0.0 : t * (-s * u(0) - c * u(1));
      const double a1 = options_.frozen_heading ? 0.0 : t * (c * u(0) - s * u(1));
      for (int j = 0; j < nc_; ++j) {
        Matrix3d& next = Sens(k + 1, j);
        if (j > b) {
          next.setZero();
          continue;
        }
        next = Sens(k, j);
        next.row(0) += a0 * next.row(2);
        next.row(1) += a1 * next.row(2);
        if (j == b) {
          next(0, 0) += t * c;
          next(0, 1) -= t * s;
          next(1, 0) += t * s;
          next(1, 1) += t * c;
          next(2, 2) += t;
        }
      }
    }
  }

  // f over the current rollout; fills lambda_k and wsum_k.
  double StateAndInputCost(const VectorXd& x) {
    double f = 0.0;
    for (int k = 0; k < np_; ++k) {
      const Vector3d e = x.segment<3>(3 * Block(k)) - problem_->v_des;
      f += e.dot(options_.R.cwiseProduct(e));
    }
    if (options_.has_rate_term()) {
      for (int j = 0; j < nc_; ++j) {
        const Vector3d d = x.segment<3>(3 * j) - (j == 0 ? problem_->u_prev : Vector3d(x.segment<3>(3 * (j - 1))));
        f += d.dot(options_.rate.cwiseProduct(d));
      }
    }
    for (int k = 1; k <= np_; ++k) {
      Vector3d& lam = lambda_[k];
      Vector3d& w = wsum_[k];
      lam.setZero();
      w.setZero();
      auto add = [&](const Vector3d& weight, const Vector3d& target) {
        const Vector3d e = PoseDifference(z_[k], target);
        const Vector3d we = weight.cwiseProduct(e);
        f += we.dot(e);
        lam += we;
        w += weight;
      };
      add(options_.Q, problem_->z_des[k]);
      if (problem_->use_assumed) add(options_.F, problem_->z_assumed[k]);
      for (const UpperNeighbour& nb : problem_->neighbours) {
        add(options_.G, NeighbourTarget(nb, k));
      }
      if (k == np_) add(options_.terminal, problem_->z_des[k]);
    }
    return f;
  }

  UpperLayerOptions options_;
  int np_ = 0;
  int nc_ = 0;
  const UpperLayerProblem* problem_ = nullptr;
  std::vector<Vector3d> z_;
  std::vector<double> cos_, sin_;  // of the rotation heading at each step
  std::vector<Matrix3d> sens_;     // (np + 1) x nc blocks dz(k)/du(j)
  std::vector<Vector3d> lambda_;
  std::vector<Vector3d> wsum_;
  Vector3d sqrt_r_, sqrt_q_, sqrt_f_, sqrt_g_, sqrt_t_;
};

void UpperBounds(const UpperLayerOptions& o, VectorXd* lo, VectorXd* hi) {
  lo->resize(3 * o.nc);
  hi->resize(3 * o.nc);
  for (int j = 0; j < o.nc; ++j) {
    lo->segment<3>(3 * j) = o.input_min;
    hi->segment<3>(3 * j) = o.input_max;
  }
}

VectorXd PackUpper(const std::vector<Vector3d>& inputs, int nc, const Vector3d& fallback) {
  VectorXd x(3 * nc);
  for (int j = 0; j < nc; ++j) {
    const size_t idx = static_cast<size_t>(j);
    x.segment<3>(3 * j) = idx < inputs.size()   ? inputs[idx]
                          : inputs.empty()      ? fallback
                                                : inputs.back();
  }
  return x;
}

// ---------------------------------------------------------------------------
// Lower layer model.

using Matrix35d = Eigen::Matrix<double, 3, 5>;
using Matrix52d = Eigen::Matrix<double, 5, 2>;
using Matrix5d = Eigen::Matrix<double, 5, 5>;

int Sign(double a) { return (a > 0.0) - (a < 0.0); }

// sum_d rho_d grad^2 n_d(nu), the contracted Hessian of n(nu) =
// C(nu) nu + D(nu) nu. Written out (c13 = c13_r r + c13_v v, see
// CoriolisAndDampingJacobian):
//   n0 = -c13_r r^2 - c13_v v r - X_u u - X_uu |u| u - X_uuu u^3
//   n1 = m_a u r - Y_v v - Y_vv |v| v - Y_rv |r| v
//        - Y_r r - Y_vr |v| r - Y_rr |r| r,                m_a = m - X_udot
//   n2 = (c13_r r + c13_v v) u - m_a u v - N_v v - N_vv |v| v - N_rv |r| v
//        - N_r r - N_vr |v| r - N_rr |r| r
// with d2(|u| u)/du2 = 2 sign(u), d2(|r| v)/dv dr = sign(r) and
// d2(|r| v)/dr2 = 0 away from r = 0 (the kinks, where the Hessian is
// undefined and sign(0) = 0 is used).
Matrix3d ContractedDampingHessian(const VesselModel& v, const Vector3d& rho,
                                  const Vector3d& nu) {
  const double c13_v = v.m - v.Y_vdot;
  const double c13_r = v.m * v.x_g - v.Y_rdot;
  const double m_a = v.m - v.X_udot;
  const int sv = Sign(nu(1)), sr = Sign(nu(2));
  Matrix3d hs;
  hs(0, 0) = rho(0) * (-2.0 * v.X_uu * Sign(nu(0)) - 6.0 * v.X_uuu * nu(0));
  hs(1, 1) = rho(1) * (-2.0 * v.Y_vv * sv) + rho(2) * (-2.0 * v.N_vv * sv);
  hs(2, 2) = -2.0 * rho(0) * c13_r - 2.0 * rho(1) * v.Y_rr * sr - 2.0 * rho(2) * v.N_rr * sr;
  hs(0, 1) = hs(1, 0) = rho(2) * (c13_v - m_a);
  hs(0, 2) = hs(2, 0) = rho(1) * m_a + rho(2) * c13_r;
  hs(1, 2) = hs(2, 1) = -rho(0) * c13_v - rho(1) * (v.Y_rv * sr + v.Y_vr * sv) -
                        rho(2) * (v.N_rv * sr + v.N_vr * sv);
  return hs;
}

// One RK4 step's stages and their derivatives in w = (nu, tau).
struct Rk4Stages {
  std::array<Vector3d, 4> y;    // stage arguments y_1 = nu, y_2, y_3, y_4
  std::array<Matrix3d, 4> f_y;  // df/dy at y_i = -M^-1 dn/dnu(y_i)
  std::array<Matrix35d, 4> dy;  // dy_i/dw
  Matrix35d dphi;               // dnu(k+1)/dw
};

class LowerModel {
 public:
  LowerModel(const VesselModel& model, const LowerLayerOptions& options)
      : model_(model), options_(options) {
    if (options.np < 1 || options.nc < 1) {
      throw std::invalid_argument("lower reference solver: np and nc must be >= 1");
    }
    np_ = options.np;
    nc_ = options.nc;
    nu_.resize(np_ + 1);
    stages_.resize(np_);
    sens_.assign(static_cast<size_t>(np_ + 1) * nc_, Matrix32d::Zero());
    wg_blocks_.resize(nc_);
    dw_const_.setZero();
    dw_const_.rightCols<2>() = model.M_inv * model.B;
    sqrt_q_ = options.Q.cwiseSqrt();
    sqrt_r_ = options.R.cwiseSqrt();
  }

  int Size() const { return 2 * nc_; }
  int Block(int k) const { return std::min(k, nc_ - 1); }
  const VesselModel& model() const { return model_; }
  const LowerLayerOptions& options() const { return options_; }
  const std::vector<Vector3d>& trajectory() const { return nu_; }

  void Bind(const LowerLayerProblem* problem) {
    if (problem->nu_ref.size() < static_cast<size_t>(np_) + 1) {
      throw std::invalid_argument("lower reference solver: nu_ref needs np + 1 entries");
    }
    problem_ = problem;
  }

  double Cost(const VectorXd& x) {
    Rollout(x, false);
    return ResidualCost(x);
  }

  double Linearize(const VectorXd& x, VectorXd* g, MatrixXd* h, MatrixXd* s) {
    Rollout(x, true);
    const double f = ResidualCost(x);
    g->setZero();
    h->setZero();
    for (int k = 0; k < np_; ++k) {
      const int b = Block(k);
      g->segment<2>(2 * b) +=
          2.0 * options_.R.cwiseProduct(x.segment<2>(2 * b) - problem_->tau_eq);
      h->diagonal().segment<2>(2 * b) += 2.0 * options_.R;
    }
    for (int k = 1; k <= np_; ++k) {
      const int last = Block(k - 1);
      const Vector3d qe = options_.Q.cwiseProduct(nu_[k] - problem_->nu_ref[k]);
      for (int i = 0; i <= last; ++i) {
        const Matrix32d& si = Sens(k, i);
        g->segment<2>(2 * i) += 2.0 * si.transpose() * qe;
        const Matrix32d qsi = options_.Q.asDiagonal() * si;
        for (int j = i; j <= last; ++j) {
          h->block<2, 2>(2 * i, 2 * j) += 2.0 * qsi.transpose() * Sens(k, j);
        }
      }
    }
    MirrorUpper(h);
    SecondOrder(s);
    return f;
  }

  void Residuals(const VectorXd& x, VectorXd* r, MatrixXd* jac) {
    const bool with_jac = jac != nullptr;
    Rollout(x, with_jac);
    const int rows = 5 * np_;
    r->resize(rows);
    if (with_jac) jac->setZero(rows, Size());
    for (int k = 1; k <= np_; ++k) {
      const int row = 3 * (k - 1);
      r->segment<3>(row) = sqrt_q_.cwiseProduct(nu_[k] - problem_->nu_ref[k]);
      if (!with_jac) continue;
      for (int j = 0; j <= Block(k - 1); ++j) {
        jac->block<3, 2>(row, 2 * j) = sqrt_q_.asDiagonal() * Sens(k, j);
      }
    }
    for (int k = 0; k < np_; ++k) {
      const int row = 3 * np_ + 2 * k;
      const int b = Block(k);
      r->segment<2>(row) = sqrt_r_.cwiseProduct(x.segment<2>(2 * b) - problem_->tau_eq);
      if (with_jac) jac->block<2, 2>(row, 2 * b) = sqrt_r_.asDiagonal();
    }
  }

 private:
  Matrix32d& Sens(int k, int j) { return sens_[static_cast<size_t>(k) * nc_ + j]; }

  // One classic RK4 step, values from VelocityDerivative (vessel.h) in the
  // order of Rk4VelocityStep. With stages, also the chain rule through the
  // four stages, K_i = dk_i/dw = f_y(y_i) dy_i/dw + [0, M^-1 B]:
  //   dy_1/dw = [I, 0],  dy_2/dw = [I, 0] + h/2 K_1,
  //   dy_3/dw = [I, 0] + h/2 K_2,  dy_4/dw = [I, 0] + h K_3,
  //   dnu(k+1)/dw = [I, 0] + h/6 (K_1 + 2 K_2 + 2 K_3 + K_4).
  Vector3d Step(const Vector3d& nu, const Vector2d& tau, Rk4Stages* st) const {
    const double h = options_.dt_s;
    const Vector3d& tau_d = problem_->tau_d;
    const Vector3d k1 = VelocityDerivative<double>(model_, nu, tau, tau_d);
    const Vector3d y2 = nu + (0.5 * h) * k1;
    const Vector3d k2 = VelocityDerivative<double>(model_, y2, tau, tau_d);
    const Vector3d y3 = nu + (0.5 * h) * k2;
    const Vector3d k3 = VelocityDerivative<double>(model_, y3, tau, tau_d);
    const Vector3d y4 = nu + h * k3;
    const Vector3d k4 = VelocityDerivative<double>(model_, y4, tau, tau_d);
    if (st != nullptr) {
      st->y = {nu, y2, y3, y4};
      Matrix35d base = Matrix35d::Zero();
      base.leftCols<3>().setIdentity();
      const double step[4] = {0.0, 0.5 * h, 0.5 * h, h};
      const double weight[4] = {1.0, 2.0, 2.0, 1.0};
      Matrix35d k_w = Matrix35d::Zero();  // K_{i-1}
      st->dphi = base;
      for (int i = 0; i < 4; ++i) {
        st->f_y[i] = -model_.M_inv * CoriolisAndDampingJacobian(model_, st->y[i]);
        st->dy[i] = base + step[i] * k_w;
        k_w = st->f_y[i] * st->dy[i] + dw_const_;
        st->dphi += (h / 6.0) * weight[i] * k_w;
      }
    }
    return nu + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }

  // W = grad^2_w (mu . nu(k+1)) for one step. By reverse accumulation over
  // the stages, omega_i = d(mu . nu(k+1))/dk_i (total):
  //   omega_4 = h/6 mu,  omega_3 = h/3 mu + h f_y(y_4)^T omega_4,
  //   omega_2 = h/3 mu + h/2 f_y(y_3)^T omega_3,
  //   omega_1 = h/6 mu + h/2 f_y(y_2)^T omega_2,
  // and, since f is affine in tau and tau, nu are the independent variables,
  //   W = sum_i dy_i^T (omega_i . f_yy(y_i)) dy_i,
  //   omega . f_yy(y) = -sum_d (M^-T omega)_d grad^2 n_d(y).
  Matrix5d StepCurvature(const Rk4Stages& st, const Vector3d& mu) const {
    const double h = options_.dt_s;
    const double step[4] = {0.0, 0.5 * h, 0.5 * h, h};
    const double beta[4] = {h / 6.0, h / 3.0, h / 3.0, h / 6.0};
    Matrix5d w = Matrix5d::Zero();
    Vector3d omega = beta[3] * mu;
    for (int i = 3; i >= 0; --i) {
      if (i < 3) omega = beta[i] * mu + step[i + 1] * st.f_y[i + 1].transpose() * omega;
      const Vector3d rho = model_.M_inv.transpose() * omega;
      const Matrix3d hn = ContractedDampingHessian(model_, rho, st.y[i]);
      if (i == 0) {
        w.topLeftCorner<3, 3>() -= hn;  // dy_1/dw = [I, 0]
        continue;
      }
      // Two products (a nested lazy product would redo the inner one per
      // coefficient).
      const Matrix35d hy = hn * st.dy[i];
      w.noalias() -= st.dy[i].transpose() * hy;
    }
    return w;
  }

  // s = sum_k G_k^T W_k G_k with W_k = StepCurvature(step k, mu(k+1)) and
  // G_k = d(nu(k), tau(b(k)))/dx; adjoint mu(Np) = 2 Q e(Np),
  // mu(k) = 2 Q e(k) + (dnu(k+1)/dnu(k))^T mu(k+1), e(k) = nu(k) - nu_ref[k].
  // Needs the stages of a Rollout with sensitivities.
  void SecondOrder(MatrixXd* s) {
    s->setZero();
    Vector3d mu = 2.0 * options_.Q.cwiseProduct(nu_[np_] - problem_->nu_ref[np_]);
    for (int k = np_ - 1; k >= 0; --k) {
      const int b = Block(k);
      const Matrix5d w = StepCurvature(stages_[k], mu);
      // G_k's block column j is [S(k, j); [j = b] I]: its identity rows
      // pick columns of W and rows of W G instead of multiplying by them.
      for (int j = 0; j <= b; ++j) {
        Matrix52d& wg = wg_blocks_[j];
        wg.noalias() = w.leftCols<3>() * Sens(k, j);
        if (j == b) wg += w.rightCols<2>();
      }
      for (int i = 0; i <= b; ++i) {
        for (int j = i; j <= b; ++j) {
          auto block = s->block<2, 2>(2 * i, 2 * j);
          block.noalias() += Sens(k, i).transpose() * wg_blocks_[j].topRows<3>();
          if (i == b) block += wg_blocks_[j].bottomRows<2>();
        }
      }
      if (k >= 1) {
        mu = 2.0 * options_.Q.cwiseProduct(nu_[k] - problem_->nu_ref[k]) +
             stages_[k].dphi.leftCols<3>().transpose() * mu;
      }
    }
    MirrorUpper(s);  // only the upper block triangle was accumulated
  }

  // nu(k+1) = RK4(nu(k), tau(b(k))); S(k+1, j) = dphi/dnu S(k, j) + [j = b(k)]
  // dphi/dtau.
  void Rollout(const VectorXd& x, bool sensitivities) {
    nu_[0] = problem_->nu0;
    if (sensitivities) {
      for (int j = 0; j < nc_; ++j) Sens(0, j).setZero();
    }
    for (int k = 0; k < np_; ++k) {
      const int b = Block(k);
      const Vector2d tau = x.segment<2>(2 * b);
      Rk4Stages* st = sensitivities ? &stages_[k] : nullptr;
      nu_[k + 1] = Step(nu_[k], tau, st);
      if (!sensitivities) continue;
      for (int j = 0; j < nc_; ++j) {
        Matrix32d& next = Sens(k + 1, j);
        if (j > b) {
          next.setZero();
          continue;
        }
        next.noalias() = st->dphi.leftCols<3>() * Sens(k, j);
        if (j == b) next += st->dphi.rightCols<2>();
      }
    }
  }

  double ResidualCost(const VectorXd& x) const {
    double f = 0.0;
    for (int k = 1; k <= np_; ++k) {
      const Vector3d e = nu_[k] - problem_->nu_ref[k];
      f += e.dot(options_.Q.cwiseProduct(e));
    }
    for (int k = 0; k < np_; ++k) {
      const Vector2d e = x.segment<2>(2 * Block(k)) - problem_->tau_eq;
      f += e.dot(options_.R.cwiseProduct(e));
    }
    return f;
  }

  VesselModel model_;
  LowerLayerOptions options_;
  int np_ = 0;
  int nc_ = 0;
  const LowerLayerProblem* problem_ = nullptr;
  Matrix35d dw_const_;  // df/dw at fixed y: [0, M^-1 B]
  std::vector<Vector3d> nu_;
  std::vector<Rk4Stages> stages_;
  std::vector<Matrix32d> sens_;  // (np + 1) x nc blocks dnu(k)/dtau(j)
  std::vector<Matrix52d> wg_blocks_;  // W_k G_k, block column j
  Vector3d sqrt_q_;
  Vector2d sqrt_r_;
};

void LowerBounds(const LowerLayerOptions& o, VectorXd* lo, VectorXd* hi) {
  lo->resize(2 * o.nc);
  hi->resize(2 * o.nc);
  for (int j = 0; j < o.nc; ++j) {
    lo->segment<2>(2 * j) = o.input_min;
    hi->segment<2>(2 * j) = o.input_max;
  }
}

VectorXd PackLower(const std::vector<Vector2d>& inputs, int nc, const Vector2d& fallback) {
  VectorXd x(2 * nc);
  for (int j = 0; j < nc; ++j) {
    const size_t idx = static_cast<size_t>(j);
    x.segment<2>(2 * j) = idx < inputs.size()   ? inputs[idx]
                          : inputs.empty()      ? fallback
                                                : inputs.back();
  }
  return x;
}

double MicrosecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace

// ---------------------------------------------------------------------------
// dn/dnu, differentiating CoriolisAndDamping (vessel.h) term by term:
//   c13 = m (x_g r + v) - (Y_vdot v + Y_rdot r),  c23 = (m - X_udot) u
//   n0 = -c13 r + d11 u,  d11 = -X_u - X_uu |u| - X_uuu u^2
//   n1 = c23 r + d22 v + d23 r,  d22 = -Y_v - Y_vv |v| - Y_rv |r|,
//                                d23 = -Y_r - Y_vr |v| - Y_rr |r|
//   n2 = c13 u - c23 v + d32 v + d33 r,  d32 = -N_v - N_vv |v| - N_rv |r|,
//                                        d33 = -N_r - N_vr |v| - N_rr |r|
// with d|x|/dx = sign(x) (0 at the kink).
Eigen::Matrix3d CoriolisAndDampingJacobian(const VesselModel& v, const Eigen::Vector3d& nu) {
  const double u = nu(0), sway = nu(1), r = nu(2);
  const double abs_v = std::abs(sway), abs_r = std::abs(r);
  const int sv = Sign(sway), sr = Sign(r);
  const double c13 = v.m * (v.x_g * r + sway) - (v.Y_vdot * sway + v.Y_rdot * r);
  const double c13_v = v.m - v.Y_vdot;        // dc13/dv
  const double c13_r = v.m * v.x_g - v.Y_rdot;  // dc13/dr
  const double mu_a = v.m - v.X_udot;           // dc23/du
  const double c23 = mu_a * u;
  const double d22 = -v.Y_v - v.Y_vv * abs_v - v.Y_rv * abs_r;
  const double d23 = -v.Y_r - v.Y_vr * abs_v - v.Y_rr * abs_r;
  const double d32 = -v.N_v - v.N_vv * abs_v - v.N_rv * abs_r;
  const double d33 = -v.N_r - v.N_vr * abs_v - v.N_rr * abs_r;
  Eigen::Matrix3d j;
  // d(d11 u)/du = -X_u - 2 X_uu |u| - 3 X_uuu u^2.
  j(0, 0) = -v.X_u - 2.0 * v.X_uu * std::abs(u) - 3.0 * v.X_uuu * u * u;
  j(0, 1) = -c13_v * r;
  j(0, 2) = -c13_r * r - c13;
  j(1, 0) = mu_a * r;
  // d(d22 v + d23 r)/dv = d22 + (dd22/dv) v + (dd23/dv) r
  //                     = d22 - Y_vv |v| - Y_vr sign(v) r.
  j(1, 1) = d22 - v.Y_vv * abs_v - v.Y_vr * sv * r;
  // d(c23 r + d22 v + d23 r)/dr = c23 + (dd22/dr) v + d23 + (dd23/dr) r
  //                             = c23 - Y_rv sign(r) v + d23 - Y_rr |r|.
  j(1, 2) = c23 - v.Y_rv * sr * sway + d23 - v.Y_rr * abs_r;
  j(2, 0) = c13 - mu_a * sway;
  // d(c13 u - c23 v + d32 v + d33 r)/dv
  //   = c13_v u - c23 + d32 - N_vv |v| - N_vr sign(v) r.
  j(2, 1) = c13_v * u - c23 + d32 - v.N_vv * abs_v - v.N_vr * sv * r;
  // d(c13 u + d32 v + d33 r)/dr = c13_r u - N_rv sign(r) v + d33 - N_rr |r|.
  j(2, 2) = c13_r * u - v.N_rv * sr * sway + d33 - v.N_rr * abs_r;
  return j;
}

// ---------------------------------------------------------------------------
// Upper layer API.

void UpperReferenceResiduals(const UpperLayerOptions& options,
                             const UpperLayerProblem& problem,
                             const std::vector<Eigen::Vector3d>& inputs,
                             Eigen::VectorXd* residuals, Eigen::MatrixXd* jacobian) {
  UpperModel model(options);
  model.Bind(&problem);
  model.Residuals(PackUpper(inputs, options.nc, problem.v_des), residuals, jacobian);
}

double UpperReferenceCost(const UpperLayerOptions& options, const UpperLayerProblem& problem,
                          const std::vector<Eigen::Vector3d>& inputs) {
  UpperModel model(options);
  model.Bind(&problem);
  return model.Cost(PackUpper(inputs, options.nc, problem.v_des));
}

Eigen::VectorXd UpperGradient(const UpperLayerOptions& options,
                              const UpperLayerProblem& problem,
                              const std::vector<Eigen::Vector3d>& inputs) {
  UpperModel model(options);
  model.Bind(&problem);
  const int n = model.Size();
  VectorXd g(n);
  MatrixXd h(n, n), s(n, n);
  model.Linearize(PackUpper(inputs, options.nc, problem.v_des), &g, &h, &s);
  return g;
}

Eigen::MatrixXd UpperHessian(const UpperLayerOptions& options,
                             const UpperLayerProblem& problem,
                             const std::vector<Eigen::Vector3d>& inputs) {
  UpperModel model(options);
  model.Bind(&problem);
  const int n = model.Size();
  VectorXd g(n);
  MatrixXd h(n, n), s(n, n);
  model.Linearize(PackUpper(inputs, options.nc, problem.v_des), &g, &h, &s);
  return h + s;
}

Eigen::VectorXd UpperProjectedGradient(const UpperLayerOptions& options,
                                       const UpperLayerProblem& problem,
                                       const std::vector<Eigen::Vector3d>& inputs,
                                       double bound_tolerance) {
  VectorXd lo, hi;
  UpperBounds(options, &lo, &hi);
  return ProjectGradient(PackUpper(inputs, options.nc, problem.v_des),
                         UpperGradient(options, problem, inputs), lo, hi, bound_tolerance);
}

struct UpperReferenceSolver::Impl {
  Impl(const UpperLayerOptions& options, const ReferenceSolverSettings& s)
      : model(options), settings(s), ws(model.Size()) {
    UpperBounds(options, &lo, &hi);
  }
  UpperModel model;
  ReferenceSolverSettings settings;
  BoxWorkspace ws;
  VectorXd lo, hi;
};

UpperReferenceSolver::UpperReferenceSolver(const UpperLayerOptions& options,
                                           const ReferenceSolverSettings& settings)
    : impl_(std::make_unique<Impl>(options, settings)) {}
UpperReferenceSolver::~UpperReferenceSolver() = default;
UpperReferenceSolver::UpperReferenceSolver(UpperReferenceSolver&&) noexcept = default;
UpperReferenceSolver& UpperReferenceSolver::operator=(UpperReferenceSolver&&) noexcept =
    default;

const UpperLayerOptions& UpperReferenceSolver::options() const {
  return impl_->model.options();
}

void UpperReferenceSolver::Solve(const UpperLayerProblem& problem,
                                 UpperLayerSolution* solution) {
  const auto start = std::chrono::steady_clock::now();
  Impl& s = *impl_;
  const int nc = s.model.options().nc;
  s.model.Bind(&problem);
  // Warm start, written in place (PackUpper would allocate).
  for (int j = 0; j < nc; ++j) {
    const size_t idx = static_cast<size_t>(j);
    s.ws.x.segment<3>(3 * j) = idx < problem.warm_start.size() ? problem.warm_start[idx]
                               : problem.warm_start.empty()    ? problem.v_des
                                                               : problem.warm_start.back();
  }
  const BoxResult result = MinimizeBox(&s.model, s.lo, s.hi, s.settings, &s.ws);
  // The trajectory and terminal residual of the final iterate.
  const double cost = s.model.Cost(s.ws.x);
  solution->inputs.resize(nc);
  for (int j = 0; j < nc; ++j) solution->inputs[j] = s.ws.x.segment<3>(3 * j);
  solution->trajectory.assign(s.model.trajectory().begin(), s.model.trajectory().end());
  solution->status = result.status;
  solution->iterations = result.iterations;
  solution->cost = cost;
  solution->terminal_residual = s.model.TerminalResidual();
  solution->solve_us = MicrosecondsSince(start);
}

// ---------------------------------------------------------------------------
// Lower layer API.

void LowerReferenceResiduals(const VesselModel& model, const LowerLayerOptions& options,
                             const LowerLayerProblem& problem,
                             const std::vector<Eigen::Vector2d>& inputs,
                             Eigen::VectorXd* residuals, Eigen::MatrixXd* jacobian) {
  LowerModel lower(model, options);
  lower.Bind(&problem);
  lower.Residuals(PackLower(inputs, options.nc, problem.tau_eq), residuals, jacobian);
}

double LowerReferenceCost(const VesselModel& model, const LowerLayerOptions& options,
                          const LowerLayerProblem& problem,
                          const std::vector<Eigen::Vector2d>& inputs) {
  LowerModel lower(model, options);
  lower.Bind(&problem);
  return lower.Cost(PackLower(inputs, options.nc, problem.tau_eq));
}

Eigen::VectorXd LowerGradient(const VesselModel& model, const LowerLayerOptions& options,
                              const LowerLayerProblem& problem,
                              const std::vector<Eigen::Vector2d>& inputs) {
  LowerModel lower(model, options);
  lower.Bind(&problem);
  const int n = lower.Size();
  VectorXd g(n);
  MatrixXd h(n, n), s(n, n);
  lower.Linearize(PackLower(inputs, options.nc, problem.tau_eq), &g, &h, &s);
  return g;
}

Eigen::MatrixXd LowerHessian(const VesselModel& model, const LowerLayerOptions& options,
                             const LowerLayerProblem& problem,
                             const std::vector<Eigen::Vector2d>& inputs) {
  LowerModel lower(model, options);
  lower.Bind(&problem);
  const int n = lower.Size();
  VectorXd g(n);
  MatrixXd h(n, n), s(n, n);
  lower.Linearize(PackLower(inputs, options.nc, problem.tau_eq), &g, &h, &s);
  return h + s;
}

Eigen::VectorXd LowerProjectedGradient(const VesselModel& model,
                                       const LowerLayerOptions& options,
                                       const LowerLayerProblem& problem,
                                       const std::vector<Eigen::Vector2d>& inputs,
                                       double bound_tolerance) {
  VectorXd lo, hi;
  LowerBounds(options, &lo, &hi);
  return ProjectGradient(PackLower(inputs, options.nc, problem.tau_eq),
                         LowerGradient(model, options, problem, inputs), lo, hi,
                         bound_tolerance);
}

struct LowerReferenceSolver::Impl {
  Impl(const VesselModel& vessel, const LowerLayerOptions& options,
       const ReferenceSolverSettings& s)
      : model(vessel, options), settings(s), ws(model.Size()) {
    LowerBounds(options, &lo, &hi);
  }
  LowerModel model;
  ReferenceSolverSettings settings;
  BoxWorkspace ws;
  VectorXd lo, hi;
};

LowerReferenceSolver::LowerReferenceSolver(const VesselModel& model,
                                           const LowerLayerOptions& options,
                                           const ReferenceSolverSettings& settings)
    : impl_(nullptr) {
  // The hand-derived sensitivities follow one RK4 step per lower period.
  if (options.prediction_substeps != 1) {
    throw std::invalid_argument("LowerReferenceSolver predicts one RK4 step per period");
  }
  impl_ = std::make_unique<Impl>(model, options, settings);
}
LowerReferenceSolver::~LowerReferenceSolver() = default;
LowerReferenceSolver::LowerReferenceSolver(LowerReferenceSolver&&) noexcept = default;
LowerReferenceSolver& LowerReferenceSolver::operator=(LowerReferenceSolver&&) noexcept =
    default;

const LowerLayerOptions& LowerReferenceSolver::options() const {
  return impl_->model.options();
}
const VesselModel& LowerReferenceSolver::model() const { return impl_->model.model(); }

void LowerReferenceSolver::Solve(const LowerLayerProblem& problem,
                                 LowerLayerSolution* solution) {
  const auto start = std::chrono::steady_clock::now();
  Impl& s = *impl_;
  const int nc = s.model.options().nc;
  s.model.Bind(&problem);
  for (int j = 0; j < nc; ++j) {
    const size_t idx = static_cast<size_t>(j);
    s.ws.x.segment<2>(2 * j) = idx < problem.warm_start.size() ? problem.warm_start[idx]
                               : problem.warm_start.empty()    ? problem.tau_eq
                                                               : problem.warm_start.back();
  }
  const BoxResult result = MinimizeBox(&s.model, s.lo, s.hi, s.settings, &s.ws);
  const double cost = s.model.Cost(s.ws.x);
  solution->inputs.resize(nc);
  for (int j = 0; j < nc; ++j) solution->inputs[j] = s.ws.x.segment<2>(2 * j);
  solution->trajectory.assign(s.model.trajectory().begin(), s.model.trajectory().end());
  solution->status = result.status;
  solution->iterations = result.iterations;
  solution->cost = cost;
  solution->solve_us = MicrosecondsSince(start);
}

}  // namespace usvdmpc
