// One trial: the fleet of vessel controllers (vessel_controller.h), the
// network (network.h) and the plant (plant.h), stepped in the order of
// SPEC §6.2, with the trial's records and metrics.
//
// The Scenario is shared read-only; all mutable scratch (the Ceres problems
// of both layers) lives in a TrialWorkspace, one per thread, reused across
// trials.
//
// Every vessel in a TrialResult is a 0-based index (model/vessel_id.h): the
// events, the declarations, the residual records' senders and the order of
// `vessels`; the run document's 1-based ids are written by io/run_output.h.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "usvdmpc/agent/events.h"
#include "usvdmpc/agent/trial_hooks.h"
#include "usvdmpc/layers/lower_layer.h"
#include "usvdmpc/sim/metrics.h"
#include "usvdmpc/model/scenario.h"
#include "usvdmpc/layers/upper_layer.h"
#include "usvdmpc/agent/vessel_controller.h"

namespace usvdmpc {

struct TrialOptions {
  uint64_t seed = 0;         // master seed (sweep) or the run's seed
  uint64_t trial_index = 0;  // trial k: its streams come from (seed, k) alone
  bool record_trace = true;  // per-step vessel records (usvdmpc run)
  // Observers of each layer problem and faults injected into its solve
  // (trial_hooks.h), not owned, called on the trial's thread in the order
  // of its solves; null (the default) costs one branch per solve.
  TrialHooks* hooks = nullptr;
};

struct ResidualRecord {
  int sender = 0;  // 0-based
  double r = 0.0;
  int sent_step = -1;  // the step the verified message was sent at (the step itself without latency)
};

// Per-step record of one vessel (SPEC §13 `vessels[]`).
struct VesselTrace {
  std::vector<Eigen::Vector3d> pose;
  std::vector<Eigen::Vector3d> velocity;
  // The lower layer's velocity state nu(t) (paper Fig. 8): the vessel's own
  // in the dynamic plant, the lower layer's model state in the kinematic one.
  std::vector<Eigen::Vector3d> lower_output;
  std::vector<Eigen::Vector3d> upper_input;
  std::vector<Eigen::Vector2d> lower_input;
  std::vector<std::vector<ResidualRecord>> residuals;
};

// Raw solve records of one layer over a trial.
struct LayerSolveRecord {
  std::vector<double> solve_us;  // wall time of each solve
  long long iterations = 0;
  int failures = 0;
  int not_converged = 0;  // iteration cap reached (result still used)
  // `reference` backend: solves it ran, and those Ceres solved again.
  int reference_solves = 0;
  int fallbacks = 0;
  double max_terminal_residual = 0.0;  // upper layer only
};

// The thread's CPU time and the wall time of each step (clock.h): one CPU
// clock read per step keeps them under 1% of a trial, where a read around
// every solve would cost more than a reference-solver solve. wall - CPU is
// the time the thread did not run (preemption by other processes), so a
// summary can say how much of a solve-time tail is the machine's.
struct StepTiming {
  std::vector<double> cpu_us;        // per step run
  std::vector<double> preempted_us;  // per step: max(0, wall - CPU)
  double cpu_us_total = 0.0;
  double wall_us_total = 0.0;
};

struct TrialResult {
  int steps_run = 0;  // < steps when the trial diverged and was stopped
  std::vector<double> formation_error;  // E(t)
  std::vector<double> shape_error;      // S(t)
  std::vector<PairSeparation> separation;  // the closest pair at t (true positions)
  std::vector<VesselTrace> vessels;     // empty unless record_trace
  std::vector<Event> events;
  // The links declared failed, in the order declared: what the metrics
  // read (each is also a link_declared_failed event above).
  std::vector<Declaration> declarations;
  LayerSolveRecord upper, lower;
  StepTiming timing;
  TrialMetrics metrics;
};

// Per-thread scratch: both layers' solvers, rebuilt only when a scenario
// with different layer options arrives.
class TrialWorkspace {
 public:
  TrialWorkspace();
  ~TrialWorkspace();
  TrialWorkspace(const TrialWorkspace&) = delete;
  TrialWorkspace& operator=(const TrialWorkspace&) = delete;

  // The solvers of slot `slot`: one per class of a mixed fleet (slot 0 the
  // fleet-wide vessels), each reused while its options stay the same.
  UpperLayerSolver& upper(const UpperLayerOptions& options, int slot = 0);
  LowerLayerSolver& lower(const VesselModel& model, const LowerLayerOptions& options,
                          int slot = 0);

 private:
  std::vector<std::unique_ptr<UpperLayerSolver>> upper_;
  std::vector<std::unique_ptr<LowerLayerSolver>> lower_;
};

// Whether a trial can run `scenario`: false, with *error (if not null)
// naming the first field that breaks a rule ("Scenario.faults[0].agent = 7:
// must be a vessel id in 1..6"), when sizes, ids or steps would take the
// trial out of range. The scenario reader refuses all of these first, with
// the file and path; this is for a Scenario built in code.
bool IsRunnable(const Scenario& scenario, std::string* error);

class FleetSimulation {
 public:
  // Throws std::invalid_argument when !IsRunnable(scenario) or workspace is
  // null, and (from the layers' constructors) when the layer options the
  // scenario gives are not valid (layer_types.h).
  FleetSimulation(const Scenario& scenario, const TrialOptions& options, TrialWorkspace* workspace);
  ~FleetSimulation();
  FleetSimulation(const FleetSimulation&) = delete;
  FleetSimulation& operator=(const FleetSimulation&) = delete;

  // Advances one step (SPEC §6.2). Returns false once the trial is over
  // (all steps run, or diverged).
  bool Step();
  int step() const;

  // Computes the metrics and hands the result over; call once, at the end.
  TrialResult Finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Runs a whole trial (throws as FleetSimulation's constructor).
TrialResult RunTrial(const Scenario& scenario, const TrialOptions& options,
                     TrialWorkspace* workspace);

}  // namespace usvdmpc
