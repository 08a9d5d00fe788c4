// Upper layer: the distributed MPC of paper §3.1 (problem F_i), SPEC §7.
//
// Decision variables u(0..N_c-1), u = (surge, sway, yaw rate), box bounded;
// move blocking u(k) = u(N_c-1) for k >= N_c. Prediction (forward Euler):
//
//   z(k+1) = z(k) + T R(psi(k)) u(k) + (d_hat, 0)          (nonlinear)
//   z(k+1) = z(k) + T R(psi(0)) u(k) + (d_hat, 0)          (frozen heading)
//
// Cost (SPEC §7), term by term:
//   sum_{k=1..Np} |z(k) - z_des(k)|^2_Q
//               + |z(k) - z_a(k)|^2_F          (if F term)
//               + sum_j |z(k) - z_j(k) - (o_i - o_j)|^2_G
//   + sum_{k=0..Np-1} |u(k) - V_des|^2_R
//   + |z(Np) - z_des(Np)|^2_{W_T}
//   + sum_{j=0..Nc-1} |u(j) - u(j-1)|^2_{W_D}   (if W_D != 0)
// with u(-1) = the vessel's measured body velocity: the rates a hull's
// lower layer can deliver (not in the paper; zero by default).
// The Ceres problem carries it in 3 Np + 3 Nc + 1 (+ 3 Nc) residuals: the
// terms at each z(k) merged into one weighted residual per component, the
// move-blocked input terms into one per decision input, and their constant
// remainder in the last (src/layers/upper_layer.cc); UpperResidualCount
// (src/layers/upper_residuals.h) counts the terms one by one, as the
// reference solver lays them out.
// Heading differences are wrapped to (-pi, pi].
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "usvdmpc/layers/layer_types.h"

namespace usvdmpc {

// Rolls the prediction model out from z0 with the move-blocked inputs.
void UpperRollout(const UpperLayerOptions& options,
                  const Eigen::Vector3d& z0,
                  const Eigen::Vector2d& d_hat,
                  const std::vector<Eigen::Vector3d>& inputs,
                  std::vector<Eigen::Vector3d>* trajectory);

// Evaluates the cost of SPEC §7 (sum of squared residuals, without the 1/2 of
// Ceres) for a move-blocked input sequence: a plain-double implementation
// apart from the Ceres residuals, used by tests and for the cost of the
// fallback after a failed solve. (The reference solver has its own,
// UpperReferenceCost in reference_solver.h.)
double UpperCost(const UpperLayerOptions& options,
                 const UpperLayerProblem& problem,
                 const std::vector<Eigen::Vector3d>& inputs);

// A per-thread workspace holding the Ceres problem, its buffers and options.
// The Ceres problem is built once per structure (N_p, N_c, F term, number of
// neighbours) and reused across solves; only the data it points at changes.
namespace internal {
struct SolveInjection;  // src/layers/solve_injection.h (trials and tests)
}

class UpperLayerSolver {
 public:
  // Throws std::invalid_argument when !options.IsValid (the message names
  // the field and its range).
  explicit UpperLayerSolver(const UpperLayerOptions& options);
  ~UpperLayerSolver();
  UpperLayerSolver(const UpperLayerSolver&) = delete;
  UpperLayerSolver& operator=(const UpperLayerSolver&) = delete;

  const UpperLayerOptions& options() const { return options_; }

  // Solves problem F_i. Never throws on a numerical failure: the status says
  // so and the solution then holds the warm start, rolled out. With
  // options.solver == kReference the reference solver (reference_solver.h)
  // solves it; if it does not converge, Ceres solves it again from the warm
  // start and the solution's `fallback` is set.
  void Solve(const UpperLayerProblem& problem, UpperLayerSolution* solution);

 private:
  friend struct internal::SolveInjection;
  // Solve with `fault` injected (SolveFault); kNone is Solve.
  void SolveInjected(const UpperLayerProblem& problem,
                     UpperLayerSolution* solution,
                     SolveFault fault);

  struct Impl;
  UpperLayerOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace usvdmpc
