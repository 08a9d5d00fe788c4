// Lower layer: the velocity-tracking MPC of paper §3.2 (problem P_i), SPEC §10.
//
// Decision variables tau(0..N_c-1), tau = (thrust, rudder), box bounded, move
// blocking beyond N_c. Prediction: RK4 of the vessel dynamics over each lower
// period h (one step, or `prediction_substeps` steps of h / substeps for a
// vessel whose damping makes a long step unstable), from nu(0):
//
//   nu(k+1) = RK4(nu(k), tau(k), tau_d, h)
//
// Cost, as squared residuals:
//   sum_{k=1..Np} |nu(k) - nu_ref(k)|^2_Qd       3 Np residuals
//   + sum_{k=0..Np-1} |tau(k) - tau_eq|^2_Rd     2 Nc residuals (the n_j
//     equal terms of each move-blocked input tau(j) as one, weight n_j Rd)
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "usvdmpc/model/solve_status.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {

struct LowerLayerOptions {
  double dt_s = 2.0;  // lower-layer period h
  int prediction_substeps = 1;  // RK4 steps per lower period in the prediction
  int np = 5;
  int nc = 4;
  Eigen::Vector3d Q = Eigen::Vector3d::Ones();
  Eigen::Vector2d R = Eigen::Vector2d::Ones();
  Eigen::Vector2d input_min = Eigen::Vector2d::Constant(-1.0);
  Eigen::Vector2d input_max = Eigen::Vector2d::Constant(1.0);
  double function_tolerance = 1e-8;
  int max_iterations = 100;
  SolverBackend solver = SolverBackend::kCeres;  // scenario lower.solver
};

// The data of problem P_i at one step: the velocity reference handed down by
// the upper layer (nothing else crosses the seam between the layers).
struct LowerLayerProblem {
  Eigen::Vector3d nu0 = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> nu_ref;  // size Np + 1, entry 0 unused
  Eigen::Vector2d tau_eq = Eigen::Vector2d::Zero();
  Eigen::Vector3d tau_d = Eigen::Vector3d::Zero();  // known body-frame disturbance
  std::vector<Eigen::Vector2d> warm_start;          // N_c inputs
};

struct LowerLayerSolution {
  std::vector<Eigen::Vector2d> inputs;        // N_c decision inputs
  std::vector<Eigen::Vector3d> trajectory;    // nu*(k|t), k = 0..Np
  SolveStatus status = SolveStatus::kFailure;
  int iterations = 0;
  double cost = 0.0;
  double solve_us = 0.0;
  bool fallback = false;  // as UpperLayerSolution::fallback
  const Eigen::Vector2d& first_input() const { return inputs.front(); }
};

void LowerRollout(const VesselModel& model,
                  const LowerLayerOptions& options,
                  const Eigen::Vector3d& nu0,
                  const Eigen::Vector3d& tau_d,
                  const std::vector<Eigen::Vector2d>& inputs,
                  std::vector<Eigen::Vector3d>* trajectory);

// Plain-double cost of SPEC §10 (sum of squared residuals).
double LowerCost(const VesselModel& model,
                 const LowerLayerOptions& options,
                 const LowerLayerProblem& problem,
                 const std::vector<Eigen::Vector2d>& inputs);

// Residuals of the Ceres problem P_i.
int LowerResidualCount(int np, int nc);

class LowerLayerSolver {
 public:
  LowerLayerSolver(const VesselModel& model, const LowerLayerOptions& options);
  ~LowerLayerSolver();
  LowerLayerSolver(const LowerLayerSolver&) = delete;
  LowerLayerSolver& operator=(const LowerLayerSolver&) = delete;

  const LowerLayerOptions& options() const { return options_; }
  const VesselModel& model() const { return model_; }

  // As UpperLayerSolver::Solve: a failure falls back on the warm start.
  void Solve(const LowerLayerProblem& problem,
             LowerLayerSolution* solution,
             InjectedFault inject = InjectedFault::kNone);

 private:
  struct Impl;
  VesselModel model_;
  LowerLayerOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace usvdmpc
