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
// The Ceres problem carries it in 3 Np + 3 Nc + 1 (+ 3 Nc) residuals: the
// terms at each z(k) merged into one weighted residual per component, the
// move-blocked input terms into one per decision input, and their constant
// remainder in the last (src/upper_layer.cc); UpperResidualCount counts the
// terms one by one, as the reference solver lays them out.
// with u(-1) = the vessel's measured body velocity: the rates a hull's
// lower layer can deliver (not in the paper; zero by default).
// Heading differences are wrapped to (-pi, pi].
#pragma once

#include <array>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "usvdmpc/model/solve_status.h"

namespace usvdmpc {

struct UpperLayerOptions {
  double dt_s = 2.0;
  int np = 5;
  int nc = 4;
  bool frozen_heading = false;
  Eigen::Vector3d Q = Eigen::Vector3d::Ones();
  Eigen::Vector3d R = Eigen::Vector3d::Ones();
  Eigen::Vector3d F = Eigen::Vector3d::Ones();
  Eigen::Vector3d G = Eigen::Vector3d::Ones();
  Eigen::Vector3d terminal = Eigen::Vector3d::Constant(100.0);
  Eigen::Vector3d rate = Eigen::Vector3d::Zero();  // W_D on input changes (scenario upper.rate)
  bool has_rate_term() const { return (rate.array() != 0.0).any(); }
  Eigen::Vector3d input_min = Eigen::Vector3d::Constant(-2.0);
  Eigen::Vector3d input_max = Eigen::Vector3d::Constant(2.0);
  // Ceres stopping rules (SPEC §7).
  double function_tolerance = 1e-8;
  int max_iterations = 100;
  SolverBackend solver = SolverBackend::kCeres;  // scenario upper.solver
};

// A neighbour's accepted assumed trajectory, already aligned with this step:
// trajectory[k] is its plan for time t + k, k = 0..Np.
struct UpperNeighbour {
  std::vector<Eigen::Vector3d> trajectory;
  Eigen::Vector2d offset_difference = Eigen::Vector2d::Zero();  // o_i - o_j (world)
};

// The data of problem F_i at one step. Vectors indexed by k = 0..Np; entry 0
// of z_des / z_assumed is unused by the cost (z(0) is fixed).
struct UpperLayerProblem {
  Eigen::Vector3d z0 = Eigen::Vector3d::Zero();
  Eigen::Vector2d d_hat = Eigen::Vector2d::Zero();  // per-step drift estimate (L)
  Eigen::Vector3d v_des = Eigen::Vector3d::Zero();  // (speed, 0, 0)
  // u(-1) of the rate term: the measured body velocity.
  Eigen::Vector3d u_prev = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> z_des;               // size Np + 1
  bool use_assumed = false;
  std::vector<Eigen::Vector3d> z_assumed;  // size Np + 1 when use_assumed
  std::vector<UpperNeighbour> neighbours;
  // Initial guess, N_c inputs (already the shifted previous solution).
  std::vector<Eigen::Vector3d> warm_start;
};

struct UpperLayerSolution {
  std::vector<Eigen::Vector3d> inputs;      // N_c decision inputs
  std::vector<Eigen::Vector3d> trajectory;  // z*(k|t), k = 0..Np
  SolveStatus status = SolveStatus::kFailure;
  int iterations = 0;
  double cost = 0.0;
  double terminal_residual = 0.0;  // |sqrt(W_T) (z(Np) - z_des(Np))|
  double solve_us = 0.0;           // wall time of the solve on this thread
  // `reference` backend: the reference solve did not converge and Ceres
  // solved the problem again (iterations then count both).
  bool fallback = false;
  // Applied input u*(0|t) (move-blocked input sequence element 0).
  const Eigen::Vector3d& first_input() const { return inputs.front(); }
};

// Rolls the prediction model out from z0 with the move-blocked inputs.
void UpperRollout(const UpperLayerOptions& options,
                  const Eigen::Vector3d& z0,
                  const Eigen::Vector2d& d_hat,
                  const std::vector<Eigen::Vector3d>& inputs,
                  std::vector<Eigen::Vector3d>* trajectory);

// Evaluates the cost of SPEC §7 (sum of squared residuals, without the 1/2 of
// Ceres) for a move-blocked input sequence. An independent plain-double
// implementation, used by tests and by the reference solver.
double UpperCost(const UpperLayerOptions& options,
                 const UpperLayerProblem& problem,
                 const std::vector<Eigen::Vector3d>& inputs);

// Number of term-by-term residuals of problem F_i for a given structure
// (the layout of UpperReferenceResiduals).
int UpperResidualCount(int np, int nc, bool use_assumed, int num_neighbours, bool rate_term);

// A per-thread workspace holding the Ceres problem, its buffers and options.
// The Ceres problem is built once per structure (N_p, N_c, F term, number of
// neighbours) and reused across solves; only the data it points at changes.
class UpperLayerSolver {
 public:
  explicit UpperLayerSolver(const UpperLayerOptions& options);
  ~UpperLayerSolver();
  UpperLayerSolver(const UpperLayerSolver&) = delete;
  UpperLayerSolver& operator=(const UpperLayerSolver&) = delete;

  const UpperLayerOptions& options() const { return options_; }

  // Solves problem F_i. Never throws on a numerical failure: the status says
  // so and the solution then holds the warm start, rolled out. `inject`
  // (tests only) makes this solve fail. With options.solver == kReference
  // the reference solver (reference_solver.h) solves it; if it does not
  // converge, Ceres solves it again from the warm start and the solution's
  // `fallback` is set.
  void Solve(const UpperLayerProblem& problem,
             UpperLayerSolution* solution,
             InjectedFault inject = InjectedFault::kNone);

 private:
  struct Impl;
  UpperLayerOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace usvdmpc
