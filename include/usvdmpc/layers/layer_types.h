// The value types at the seam of the layers: what a caller hands either
// backend of either layer (the options and one step's problem) and what it
// gets back (the solution), the same for Ceres (upper_layer.h, lower_layer.h)
// and the dense reference solvers (reference_solver.h).
//
// Every options struct checks itself (IsValid, after Ceres'
// Solver::Options::IsValid); each solver's constructor calls it and throws
// std::invalid_argument with the message, so that a program linking the
// library cannot build a solver its options would crash.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "usvdmpc/layers/limits.h"
#include "usvdmpc/model/solver_backend.h"

namespace usvdmpc {

// How a layer solve ended (both layers, both backends).
enum class SolveStatus {
  kConverged,      // the solver's convergence test passed
  kNoConvergence,  // iteration cap reached: the result is still used
  kFailure,        // failed or non-finite: the controller applies its fallback
};

const char* ToString(SolveStatus s);

// A fault a test injects into one solve (TrialHooks::OnSolve, agent/
// trial_hooks.h). kFailure makes the solver report a failure; kNonFinite
// overwrites its result with NaN, which the solver's own finiteness check
// must catch. Either way the solver then applies its fallback, as on a real
// failure. kReferenceNoConvergence makes the `reference` backend's solve
// report that it did not converge, so that Ceres solves the problem again
// (no effect on the Ceres backend). The public Solve never injects anything.
enum class SolveFault { kNone, kFailure, kNonFinite, kReferenceNoConvergence };

// ---------------------------------------------------------------------------
// Upper layer (problem F_i, SPEC §7; the cost in upper_layer.h).

struct UpperLayerOptions {
  double dt_s = 2.0;
  int np = 5;  // prediction horizon N_p, 1..kMaxHorizon
  int nc = 4;  // control horizon N_c, 1..kMaxControlHorizon and <= np
  bool frozen_heading = false;
  // Diagonal weights, finite and >= 0.
  Eigen::Vector3d Q = Eigen::Vector3d::Ones();
  Eigen::Vector3d R = Eigen::Vector3d::Ones();
  Eigen::Vector3d F = Eigen::Vector3d::Ones();
  Eigen::Vector3d G = Eigen::Vector3d::Ones();
  Eigen::Vector3d terminal = Eigen::Vector3d::Constant(100.0);
  Eigen::Vector3d rate = Eigen::Vector3d::Zero();  // W_D on input changes (scenario upper.rate)
  bool has_rate_term() const { return (rate.array() != 0.0).any(); }
  // The box of u = (surge, sway, yaw rate): finite, input_min <= input_max.
  Eigen::Vector3d input_min = Eigen::Vector3d::Constant(-2.0);
  Eigen::Vector3d input_max = Eigen::Vector3d::Constant(2.0);
  // Ceres stopping rules (SPEC §7).
  double function_tolerance = 1e-8;
  int max_iterations = 100;
  SolverBackend solver = SolverBackend::kCeres;  // scenario upper.solver

  // True if every field is in its range; otherwise false, and *error (if not
  // null) names the first field that is not, its value and the range.
  bool IsValid(std::string* error) const;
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

// ---------------------------------------------------------------------------
// Lower layer (problem P_i, SPEC §10; the cost in lower_layer.h).

struct LowerLayerOptions {
  double dt_s = 2.0;  // lower-layer period h
  int prediction_substeps = 1;  // RK4 steps per lower period in the prediction, >= 1
  int np = 5;  // 1..kMaxHorizon
  int nc = 4;  // 1..kMaxControlHorizon and <= np
  // Diagonal weights, finite and >= 0.
  Eigen::Vector3d Q = Eigen::Vector3d::Ones();
  Eigen::Vector2d R = Eigen::Vector2d::Ones();
  // The box of tau = (thrust, rudder): finite, input_min <= input_max.
  Eigen::Vector2d input_min = Eigen::Vector2d::Constant(-1.0);
  Eigen::Vector2d input_max = Eigen::Vector2d::Constant(1.0);
  double function_tolerance = 1e-8;
  int max_iterations = 100;
  SolverBackend solver = SolverBackend::kCeres;  // scenario lower.solver

  // As UpperLayerOptions::IsValid.
  bool IsValid(std::string* error) const;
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

}  // namespace usvdmpc
