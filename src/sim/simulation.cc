#include "usvdmpc/sim/simulation.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "base/clock.h"
#include "usvdmpc/base/geometry.h"
#include "usvdmpc/net/network.h"
#include "usvdmpc/sim/plant.h"
#include "usvdmpc/sim/sensing.h"
#include "usvdmpc/net/topology.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {

namespace {

bool SameUpperOptions(const UpperLayerOptions& a, const UpperLayerOptions& b) {
  return a.dt_s == b.dt_s && a.np == b.np && a.nc == b.nc &&
         a.frozen_heading == b.frozen_heading && a.Q == b.Q && a.R == b.R && a.F == b.F &&
         a.G == b.G && a.terminal == b.terminal && a.rate == b.rate && a.input_min == b.input_min &&
         a.input_max == b.input_max && a.function_tolerance == b.function_tolerance &&
         a.max_iterations == b.max_iterations && a.solver == b.solver;
}

bool SameLowerOptions(const LowerLayerOptions& a, const LowerLayerOptions& b) {
  return a.dt_s == b.dt_s && a.prediction_substeps == b.prediction_substeps && a.np == b.np &&
         a.nc == b.nc && a.Q == b.Q && a.R == b.R &&
         a.input_min == b.input_min && a.input_max == b.input_max &&
         a.function_tolerance == b.function_tolerance && a.max_iterations == b.max_iterations &&
         a.solver == b.solver;
}

}  // namespace

TrialWorkspace::TrialWorkspace() = default;
TrialWorkspace::~TrialWorkspace() = default;

UpperLayerSolver& TrialWorkspace::upper(const UpperLayerOptions& options, int slot) {
  if (upper_.size() <= static_cast<std::size_t>(slot)) upper_.resize(slot + 1);
  std::unique_ptr<UpperLayerSolver>& solver = upper_[slot];
  if (!solver || !SameUpperOptions(solver->options(), options)) {
    solver = std::make_unique<UpperLayerSolver>(options);
  }
  return *solver;
}

LowerLayerSolver& TrialWorkspace::lower(const VesselModel& model,
                                        const LowerLayerOptions& options, int slot) {
  if (lower_.size() <= static_cast<std::size_t>(slot)) lower_.resize(slot + 1);
  std::unique_ptr<LowerLayerSolver>& solver = lower_[slot];
  if (!solver || !SameDynamics(solver->model(), model) ||
      !SameLowerOptions(solver->options(), options)) {
    solver = std::make_unique<LowerLayerSolver>(model, options);
  }
  return *solver;
}

namespace {

// The vessels of one class of a mixed fleet (scenario `vessels`), or the
// fleet-wide ones: the scenario as their controllers see it, their hulls,
// the model both layers predict with (SPEC §15 `controller`), the context
// their controllers share and the workspace's solvers for them. Heap-held:
// the context points at the scenario and the model.
struct VesselClass {
  std::unique_ptr<Scenario> own;  // a class's view; null for the fleet-wide one
  const Scenario* scenario = nullptr;
  VesselModel hull;
  VesselModel controller_model;
  std::unique_ptr<ControllerContext> context;
  UpperLayerSolver* upper_solver = nullptr;
  LowerLayerSolver* lower_solver = nullptr;
};

std::unique_ptr<VesselClass> MakeClass(const Scenario& s, int k, TrialWorkspace* ws) {
  auto c = std::make_unique<VesselClass>();
  if (k >= 0) c->own = std::make_unique<Scenario>(s.ForClass(k));
  c->scenario = k >= 0 ? c->own.get() : &s;
  const Scenario& view = *c->scenario;
  c->hull = MakeVesselModel(view.vessel);
  if (k >= 0) {
    const HullPerturbation& h = s.vessel_classes[k].hull;
    if (!h.none()) c->hull = PerturbedModel(c->hull, {h.mass_error, h.inertia_error, h.damping_error});
  }
  c->controller_model = PerturbedModel(
      MakeVesselModel(view.controller.vessel.value_or(view.vessel)),
      {view.controller.mass_error, view.controller.inertia_error, view.controller.damping_error});
  c->context = std::make_unique<ControllerContext>(view, c->controller_model);
  c->upper_solver = &ws->upper(c->context->upper, k + 1);
  c->lower_solver = &ws->lower(c->controller_model, c->context->lower, k + 1);
  return c;
}

std::vector<std::unique_ptr<VesselClass>> MakeClasses(const Scenario& s, TrialWorkspace* ws) {
  std::vector<std::unique_ptr<VesselClass>> classes;
  for (int k = -1; k < static_cast<int>(s.vessel_classes.size()); ++k) {
    classes.push_back(MakeClass(s, k, ws));
  }
  return classes;
}

// The class of each vessel: classes[0] for the fleet-wide ones.
std::vector<VesselClass*> ClassPerVessel(const Scenario& s,
                                         const std::vector<std::unique_ptr<VesselClass>>& classes) {
  std::vector<VesselClass*> out;
  for (int i = 0; i < s.num_vessels(); ++i) out.push_back(classes[s.ClassOf(i) + 1].get());
  return out;
}

std::vector<const VesselModel*> Hulls(const std::vector<VesselClass*>& class_of) {
  std::vector<const VesselModel*> hulls;
  for (const VesselClass* c : class_of) hulls.push_back(&c->hull);
  return hulls;
}

}  // namespace

struct FleetSimulation::Impl {
  const Scenario& s;
  TrialOptions options;
  // classes[0]: the fleet-wide vessels; classes[k + 1]: scenario class k.
  std::vector<std::unique_ptr<VesselClass>> classes;
  std::vector<VesselClass*> class_of;  // per vessel
  const ControllerContext& context;    // the fleet-wide one: reference path and slots
  Plant plant;
  Sensing sensing;
  Network network;
  std::vector<VesselController> fleet;
  int n = 0;
  int t = 0;
  bool diverged = false;
  TrialResult result;
  // Per vessel and layer (upper, lower): a solve that did not fail.
  std::vector<std::array<bool, 2>> solved;
  bool clock_started = false;
  double step_cpu0 = 0.0, step_wall0 = 0.0;
  std::vector<Eigen::Vector2d> positions;  // scratch of RecordErrors
  // What each vessel measures of itself at the start of the step.
  std::vector<Eigen::Vector3d> measured_pose, measured_nu;
  long long stale_messages = 0;  // arrived overtaken by a later-sent message

  Impl(const Scenario& scenario, const TrialOptions& opts, TrialWorkspace* ws)
      : s(scenario),
        options(opts),
        classes(MakeClasses(scenario, ws)),
        class_of(ClassPerVessel(scenario, classes)),
        context(*classes[0]->context),
        plant(scenario, Hulls(class_of), opts.seed, opts.trial_index),
        sensing(scenario.sensing, opts.seed, opts.trial_index),
        network(scenario, opts.seed, opts.trial_index) {
    n = s.num_vessels();
    solved.assign(n, {false, false});
    measured_pose.resize(n);
    measured_nu.resize(n);
    // Before step 0 (SPEC D16): every vessel has accepted every sender's
    // initial message, on active and backup links alike.
    fleet.reserve(n);
    for (int i = 0; i < n; ++i) {
      fleet.emplace_back(*class_of[i]->context, i, plant.state(i).pose, plant.state(i).nu);
    }
    const Topology topology = BuildTopology(s.topology, n);
    for (int i = 0; i < n; ++i) {
      for (int j : topology.senders[i]) fleet[i].Listen(j, false, fleet[j].outbox());
      for (int j : topology.backups[i]) fleet[i].Listen(j, true, fleet[j].outbox());
    }
    if (options.record_trace) {
      result.vessels.resize(n);
      for (VesselTrace& tr : result.vessels) {
        tr.pose.reserve(s.steps);
        tr.velocity.reserve(s.steps);
        tr.lower_output.reserve(s.steps);
        tr.upper_input.reserve(s.steps);
        tr.lower_input.reserve(s.steps);
        tr.residuals.reserve(s.steps);
      }
    }
  }

  void RecordSolve(double us, int iterations, SolveStatus status, LayerSolveRecord* rec, int i,
                   Layer layer, SolverBackend backend, bool fallback) {
    rec->solve_us.push_back(us);
    if (backend == SolverBackend::kReference) {
      ++rec->reference_solves;
      rec->fallbacks += fallback ? 1 : 0;
    }
    rec->iterations += iterations;
    if (status != SolveStatus::kFailure) solved[i][layer == Layer::kUpper ? 0 : 1] = true;
    if (status == SolveStatus::kNoConvergence) ++rec->not_converged;
    if (status == SolveStatus::kFailure) {
      ++rec->failures;
      Event e;
      e.type = EventType::kSolverFailure;
      e.step = t;
      e.vessel = i;
      e.layer = layer;
      result.events.push_back(e);
    }
  }

  // SPEC §6.2 steps 3-5 for every vessel.
  void PlanAll() {
    for (int i = 0; i < n; ++i) {
      const VesselClass& c = *class_of[i];
      const UpperLayerSolution& u =
          fleet[i].Plan(t, measured_pose[i], measured_nu[i], c.upper_solver, options.hooks);
      RecordSolve(u.solve_us, u.iterations, u.status, &result.upper, i, Layer::kUpper,
                  c.context->upper.solver, u.fallback);
      result.upper.max_terminal_residual =
          std::max(result.upper.max_terminal_residual, u.terminal_residual);
    }
  }

  // A declaration a receipt made: logged as an event where it happened and
  // kept for the metrics.
  void Record(const std::optional<Declaration>& d) {
    if (!d) return;
    result.events.push_back(DeclarationEvent(*d));
    result.declarations.push_back(*d);
  }

  // Step 6: delivery through the network, verification on receipt, then
  // switching.
  void DeliverAll(std::vector<std::vector<ResidualRecord>>* residuals) {
    for (int i = 0; i < n; ++i) {
      VesselController& receiver = fleet[i];
      for (size_t l = 0; l < receiver.links().size(); ++l) {
        const InLink& link = receiver.links()[l];
        if (link.failed) continue;
        const int sender = link.sender;
        network.Send(sender, i, t, fleet[sender].outbox());
        // What arrives now, in send order: each message sent after the last
        // accepted one is verified against the prediction for its own send
        // step; one overtaken by a later-sent message is discarded unheard.
        // A step with nothing new is a missing message once one can be due.
        bool heard = false;
        for (const Message& m : network.Arrive(sender, i, t)) {
          if (receiver.links()[l].failed) break;
          if (!receiver.IsNewer(l, m)) {
            ++stale_messages;
            continue;
          }
          heard = true;
          const VesselController::Receipt got = receiver.Receive(t, l, m);
          if (got.residual && residuals) {
            (*residuals)[i].push_back({sender, *got.residual, m.sent_step});
          }
          Record(got.declaration);
        }
        if (!heard && !receiver.links()[l].failed && t >= network.FirstDue(sender, i)) {
          Record(receiver.Receive(t, l, std::nullopt).declaration);
        }
      }
      receiver.SwitchIfNeeded(t, &result.events);
    }
  }

  // Step 7: the lower layer and the plant, to t+1, one lower period q at a
  // time: every vessel's solve (a timed batch), then every hull moves.
  void ControlAndMove() {
    const double h = context.lower.dt_s;
    for (int q = 0; q < s.lower.substeps; ++q) {
      for (int i = 0; i < n; ++i) {
        const VesselClass& c = *class_of[i];
        const LowerLayerSolution& l =
            fleet[i].Control(t, q, sensing.LowerVelocity(i, t, q, plant.lower_velocity(i)),
                             c.lower_solver, options.hooks);
        RecordSolve(l.solve_us, l.iterations, l.status, &result.lower, i, Layer::kLower,
                    c.context->lower.solver, l.fallback);
      }
      for (int i = 0; i < n; ++i) {
        const Eigen::Vector2d tau = plant.ActuatorScale(i, t) * fleet[i].thrust();
        if (q == 0 && options.record_trace) result.vessels[i].lower_input.push_back(tau);
        plant.ApplyThrust(i, tau, h);
      }
    }
    if (s.plant == PlantMode::kKinematic) {
      // Ideal inner loop: the upper layer's own prediction map (SPEC §4).
      for (int i = 0; i < n; ++i) plant.ApplyCommand(i, plant.ActuatorScale(i, t) * fleet[i].command());
    }
  }

  void RecordErrors() {
    const Eigen::Vector2d ref = context.Reference(t);
    double formation = 0.0, shape = 0.0;
    bool finite = true;
    const Eigen::Vector2d leader = plant.state(0).pose.head<2>();
    positions.resize(n);
    for (int i = 0; i < n; ++i) {
      const VesselState& v = plant.state(i);
      const Eigen::Vector2d p = v.pose.head<2>();
      positions[i] = p;
      // std::max would drop a NaN: every term is checked (SPEC §11).
      const double slot_error = (p - (ref + context.Slot(i, t))).norm();
      finite = finite && v.pose.allFinite() && v.nu.allFinite() && std::isfinite(slot_error);
      formation = std::max(formation, slot_error);
      if (i > 0) {
        const Eigen::Vector2d rel = p - leader;
        shape = std::max(shape, (rel - (context.Slot(i, t) - context.Slot(0, t))).norm());
      }
    }
    if (!finite) formation = shape = std::numeric_limits<double>::infinity();
    result.formation_error.push_back(formation);
    result.shape_error.push_back(shape);
    result.separation.push_back(ClosestPair(positions));
    if (!finite || formation > s.success.diverged) diverged = true;
  }

  // Closes the timing of the step that began at the last call, opens the
  // next one.
  void TickClocks() {
    const double cpu = ThreadCpuMicroseconds(), wall = WallMicroseconds();
    if (clock_started) {
      const double step_cpu = cpu - step_cpu0, step_wall = wall - step_wall0;
      result.timing.cpu_us.push_back(step_cpu);
      result.timing.preempted_us.push_back(std::max(0.0, step_wall - step_cpu));
      result.timing.cpu_us_total += step_cpu;
      result.timing.wall_us_total += step_wall;
    }
    step_cpu0 = cpu;
    step_wall0 = wall;
    clock_started = true;
  }

  bool Step() {
    if (t >= s.steps || diverged) return false;
    TickClocks();
    for (size_t fi = 0; fi < s.faults.size(); ++fi) {
      const FaultConfig& f = s.faults[fi];
      if (f.start == t || (f.end == t && f.end < s.steps)) {
        Event e;
        e.type = f.start == t ? EventType::kFaultStart : EventType::kFaultEnd;
        e.step = t;
        e.fault = static_cast<int>(fi);
        result.events.push_back(e);
      }
    }
    RecordErrors();
    if (diverged) {
      // The vessel records of this step would be non-finite or meaningless;
      // the error series ends here and the trial counts as diverged.
      result.formation_error.pop_back();
      result.shape_error.pop_back();
      result.separation.pop_back();
      ++t;
      return false;
    }
    // SPEC §6.2 steps 1-2: the controllers see the measurement, the metrics
    // above the truth.
    for (int i = 0; i < n; ++i) {
      measured_pose[i] = sensing.Pose(i, t, plant.state(i).pose);
      measured_nu[i] = sensing.Velocity(i, t, plant.state(i).nu);
      fleet[i].EstimateReference(t);
      fleet[i].Compensate(measured_pose[i]);
    }
    PlanAll();
    std::vector<std::vector<ResidualRecord>>* residuals = nullptr;
    std::vector<std::vector<ResidualRecord>> step_residuals;
    if (options.record_trace) {
      step_residuals.resize(n);
      residuals = &step_residuals;
      for (int i = 0; i < n; ++i) {
        VesselTrace& tr = result.vessels[i];
        tr.pose.push_back(plant.state(i).pose);
        tr.upper_input.push_back(fleet[i].command());
      }
    }
    DeliverAll(residuals);
    for (int i = 0; i < n; ++i) {
      if (options.record_trace) {
        VesselTrace& tr = result.vessels[i];
        tr.velocity.push_back(s.plant == PlantMode::kDynamic
                                  ? plant.state(i).nu
                                  : Eigen::Vector3d(plant.ActuatorScale(i, t) * fleet[i].command()));
        tr.residuals.push_back(std::move(step_residuals[i]));
        tr.lower_output.push_back(plant.lower_velocity(i));
      }
    }
    ControlAndMove();
    plant.AdvanceGusts(t);
    ++t;
    result.steps_run = t;
    return t < s.steps;
  }

  TrialResult Finish() {
    if (clock_started) TickClocks();
    clock_started = false;
    TrialOutcome outcome;
    outcome.formation_error = &result.formation_error;
    outcome.declarations = &result.declarations;
    outcome.diverged = diverged;
    outcome.separation = &result.separation;
    for (int i = 1; i < n; ++i) outcome.isolated_vessels += fleet[i].HasHealthySender() ? 0 : 1;
    if (result.steps_run > 0) {
      for (int i = 0; i < n; ++i) outcome.vessels_on_fallback += solved[i][0] && solved[i][1] ? 0 : 1;
    }
    result.metrics = ComputeTrialMetrics(s, outcome);
    if (s.network.Active()) {
      result.metrics.network = network.counts();
      result.metrics.network->stale = stale_messages;
    }
    return std::move(result);
  }
};

namespace {

// `scenario`, or std::invalid_argument before anything is built from it.
const Scenario& Runnable(const Scenario& scenario, const TrialWorkspace* workspace) {
  std::string error;
  if (!IsRunnable(scenario, &error)) throw std::invalid_argument(error);
  if (workspace == nullptr) throw std::invalid_argument("FleetSimulation: workspace is null");
  return scenario;
}

}  // namespace

FleetSimulation::FleetSimulation(const Scenario& scenario, const TrialOptions& options,
                                 TrialWorkspace* workspace)
    : impl_(std::make_unique<Impl>(Runnable(scenario, workspace), options, workspace)) {}
FleetSimulation::~FleetSimulation() = default;
bool FleetSimulation::Step() { return impl_->Step(); }
int FleetSimulation::step() const { return impl_->t; }
TrialResult FleetSimulation::Finish() { return impl_->Finish(); }

TrialResult RunTrial(const Scenario& scenario, const TrialOptions& options,
                     TrialWorkspace* workspace) {
  FleetSimulation sim(scenario, options, workspace);
  while (sim.Step()) {
  }
  return sim.Finish();
}

}  // namespace usvdmpc
