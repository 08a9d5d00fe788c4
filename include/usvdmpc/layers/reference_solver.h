// Problem-specific dense reference solvers for both MPC layers.
//
// A backend of either layer (SolverBackend::kReference, with Ceres as its
// fallback), the floor the Ceres solvers are measured against in benchmarks
// and the independent solve tests check Ceres' optimum with. They share the
// prediction maps with the Ceres path (KinematicStep, model/kinematics.h;
// VelocityDerivative, model/vessel.h) and the value types (layer_types.h),
// nothing else: the residuals of SPEC §7 and §10 are written out here again,
// with hand-derived analytic Jacobians, a deliberate cross-check of the Ceres
// residuals. (src/layers/reference_dense.h holds the engine below,
// reference_upper.cc and reference_lower.cc the two problems.)
//
// Algorithm (both layers): projected Gauss-Newton / Levenberg-Marquardt on the
// box-constrained least-squares problem  min f(x) = |r(x)|^2, lo <= x <= hi,
// with a Newton finish. Per iteration, with g = grad f = 2 J^T r,
// H = 2 J^T J and S = 2 sum_i r_i grad^2 r_i (analytic, by a discrete adjoint):
//   active set  A = { i : x_i = lo_i and g_i > 0, or x_i = hi_i and g_i < 0 }
//   step        (H + S)_FF d_F = -g_F if that is positive definite, else
//               (H_FF + mu D_FF) d_F = -g_F;  d_A = 0,  D = diag(H) (floored)
//   update      x(alpha) = P_box(x + alpha d), backtracking (Armijo) on the
//               true cost; mu grows when no alpha is accepted, so the step
//               turns into a scaled projected-gradient step (always descent).
// The residuals do not vanish at the optimum, so Gauss-Newton alone
// converges linearly, often slowly; the exact-Hessian step makes the last
// iterations quadratic, which is what lets the stop below mean "optimal".
// Stops when the projected gradient's infinity norm drops below 1e-10 or the
// relative cost decrease of a step (actual, or predicted by an undamped
// model) below 1e-12, at most 200 iterations. Buffers live in the solver
// object: after the first solve no solve allocates.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "usvdmpc/layers/layer_types.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {

struct ReferenceSolverSettings {
  int max_iterations = 200;
  // Stop when an accepted step lowers the cost by less than this fraction.
  double relative_decrease_tolerance = 1e-12;
  // Stop when |projected gradient|_inf of f = |r|^2 falls below this.
  double projected_gradient_tolerance = 1e-10;

  // max_iterations >= 0, the tolerances finite and >= 0 (as
  // UpperLayerOptions::IsValid).
  bool IsValid(std::string* error) const;
};

// ---------------------------------------------------------------------------
// Upper layer (SPEC §7). Parameter vector x = (u(0), ..., u(N_c-1)), 3 N_c.
//
// Residual layout (for UpperReferenceResiduals), blocks of 3 in this order:
//   k = 0..Np-1:  sqrt(R) (u(min(k, Nc-1)) - v_des)
//   k = 1..Np:    sqrt(Q) (z(k) - z_des[k])
//                 sqrt(F) (z(k) - z_assumed[k])                  if use_assumed
//                 sqrt(G) (z(k) - z_j[k] - (o_i - o_j, 0))       per neighbour j
//   terminal:     sqrt(W_T) (z(Np) - z_des[Np])
//   j = 0..Nc-1:  sqrt(W_D) (u(j) - u(j-1)), u(-1) = u_prev    if W_D != 0
// with every heading difference wrapped to (-pi, pi].

// Residuals r(x) and, if jacobian is not null, dr/dx (analytic).
void UpperReferenceResiduals(const UpperLayerOptions& options,
                             const UpperLayerProblem& problem,
                             const std::vector<Eigen::Vector3d>& inputs,
                             Eigen::VectorXd* residuals,
                             Eigen::MatrixXd* jacobian);

// f(x) = |r(x)|^2 (no factor 1/2).
double UpperReferenceCost(const UpperLayerOptions& options,
                          const UpperLayerProblem& problem,
                          const std::vector<Eigen::Vector3d>& inputs);

// grad f = 2 J^T r, size 3 N_c.
Eigen::VectorXd UpperGradient(const UpperLayerOptions& options,
                              const UpperLayerProblem& problem,
                              const std::vector<Eigen::Vector3d>& inputs);

// Exact Hessian of f: 2 J^T J plus the second-order residual term (the
// matrix behind the solver's Newton steps), 3 N_c x 3 N_c.
Eigen::MatrixXd UpperHessian(const UpperLayerOptions& options,
                             const UpperLayerProblem& problem,
                             const std::vector<Eigen::Vector3d>& inputs);

// grad f with component i zeroed where x_i sits at a bound (within
// bound_tolerance, or beyond it) and -g_i points out of the box. Zero exactly
// at a KKT point of the box-constrained problem.
Eigen::VectorXd UpperProjectedGradient(const UpperLayerOptions& options,
                                       const UpperLayerProblem& problem,
                                       const std::vector<Eigen::Vector3d>& inputs,
                                       double bound_tolerance = 1e-10);

class UpperReferenceSolver {
 public:
  // Throws std::invalid_argument when !options.IsValid or !settings.IsValid.
  explicit UpperReferenceSolver(const UpperLayerOptions& options,
                                const ReferenceSolverSettings& settings =
                                    ReferenceSolverSettings());
  ~UpperReferenceSolver();
  UpperReferenceSolver(UpperReferenceSolver&&) noexcept;
  UpperReferenceSolver& operator=(UpperReferenceSolver&&) noexcept;
  UpperReferenceSolver(const UpperReferenceSolver&) = delete;
  UpperReferenceSolver& operator=(const UpperReferenceSolver&) = delete;

  const UpperLayerOptions& options() const;

  // Solves problem F_i from problem.warm_start (clamped into the box; missing
  // entries repeat the last one, or v_des if there is none). Throws
  // std::invalid_argument if z_des, z_assumed or a neighbour trajectory has
  // fewer than Np + 1 entries. A non-finite cost or gradient gives status
  // kFailure with the last finite iterate (at worst the clamped warm start),
  // rolled out. kNoConvergence: the iteration limit was reached.
  void Solve(const UpperLayerProblem& problem, UpperLayerSolution* solution);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// ---------------------------------------------------------------------------
// Lower layer (SPEC §10). Parameter vector x = (tau(0), ..., tau(N_c-1)), 2 N_c.
//
// Residual layout, in this order:
//   k = 1..Np:    sqrt(Q_d) (nu(k) - nu_ref[k])                   3 each
//   k = 0..Np-1:  sqrt(R_d) (tau(min(k, Nc-1)) - tau_eq)          2 each
// nu(k+1) = one classic RK4 step of nu_dot = M^-1 (B tau + tau_d - n(nu)) of
// length options.dt_s. The model must be finalized (M_inv filled).

void LowerReferenceResiduals(const VesselModel& model,
                             const LowerLayerOptions& options,
                             const LowerLayerProblem& problem,
                             const std::vector<Eigen::Vector2d>& inputs,
                             Eigen::VectorXd* residuals,
                             Eigen::MatrixXd* jacobian);

double LowerReferenceCost(const VesselModel& model,
                          const LowerLayerOptions& options,
                          const LowerLayerProblem& problem,
                          const std::vector<Eigen::Vector2d>& inputs);

Eigen::VectorXd LowerGradient(const VesselModel& model,
                              const LowerLayerOptions& options,
                              const LowerLayerProblem& problem,
                              const std::vector<Eigen::Vector2d>& inputs);

Eigen::MatrixXd LowerHessian(const VesselModel& model,
                             const LowerLayerOptions& options,
                             const LowerLayerProblem& problem,
                             const std::vector<Eigen::Vector2d>& inputs);

Eigen::VectorXd LowerProjectedGradient(const VesselModel& model,
                                       const LowerLayerOptions& options,
                                       const LowerLayerProblem& problem,
                                       const std::vector<Eigen::Vector2d>& inputs,
                                       double bound_tolerance = 1e-10);

// dn/dnu of n(nu) = C(nu) nu + D(nu) nu (CoriolisAndDamping in vessel.h),
// derived by hand; d(|u| u)/du = 2|u|, d|u|/du = sign(u).
Eigen::Matrix3d CoriolisAndDampingJacobian(const VesselModel& model,
                                           const Eigen::Vector3d& nu);

// Predicts one RK4 step per lower period: options.prediction_substeps must be
// 1. The constructor throws std::invalid_argument otherwise, and as
// LowerLayerSolver's does (options, settings, model).
class LowerReferenceSolver {
 public:
  LowerReferenceSolver(const VesselModel& model,
                       const LowerLayerOptions& options,
                       const ReferenceSolverSettings& settings =
                           ReferenceSolverSettings());
  ~LowerReferenceSolver();
  LowerReferenceSolver(LowerReferenceSolver&&) noexcept;
  LowerReferenceSolver& operator=(LowerReferenceSolver&&) noexcept;
  LowerReferenceSolver(const LowerReferenceSolver&) = delete;
  LowerReferenceSolver& operator=(const LowerReferenceSolver&) = delete;

  const LowerLayerOptions& options() const;
  const VesselModel& model() const;

  // Solves problem P_i from problem.warm_start (clamped; missing entries
  // repeat the last one, or tau_eq). Throws std::invalid_argument if nu_ref
  // has fewer than Np + 1 entries.
  void Solve(const LowerLayerProblem& problem, LowerLayerSolution* solution);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace usvdmpc
