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

#include "usvdmpc/layers/layer_types.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {

// Plain-double cost of SPEC §10 (sum of squared residuals).
double LowerCost(const VesselModel& model,
                 const LowerLayerOptions& options,
                 const LowerLayerProblem& problem,
                 const std::vector<Eigen::Vector2d>& inputs);

namespace internal {
struct SolveInjection;  // src/layers/solve_injection.h (trials and tests)
}

class LowerLayerSolver {
 public:
  // Throws std::invalid_argument when !options.IsValid or the model is not
  // finalized (VesselModel::Finalize: M_inv finite and not zero).
  LowerLayerSolver(const VesselModel& model, const LowerLayerOptions& options);
  ~LowerLayerSolver();
  LowerLayerSolver(const LowerLayerSolver&) = delete;
  LowerLayerSolver& operator=(const LowerLayerSolver&) = delete;

  const LowerLayerOptions& options() const { return options_; }
  const VesselModel& model() const { return model_; }

  // As UpperLayerSolver::Solve: a failure falls back on the warm start.
  void Solve(const LowerLayerProblem& problem, LowerLayerSolution* solution);

 private:
  friend struct internal::SolveInjection;
  // As UpperLayerSolver::SolveInjected.
  void SolveInjected(const LowerLayerProblem& problem,
                     LowerLayerSolution* solution,
                     SolveFault fault);

  struct Impl;
  VesselModel model_;
  LowerLayerOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace usvdmpc
