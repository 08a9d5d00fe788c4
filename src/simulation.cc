#include "usvdmpc/simulation.h"

#include <algorithm>
#include <cmath>

#include "usvdmpc/geometry.h"
#include "usvdmpc/network.h"
#include "usvdmpc/rng.h"
#include "usvdmpc/topology.h"
#include "usvdmpc/vessel.h"

namespace usvdmpc {

namespace {

Eigen::Vector3d ToVector(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }
Eigen::Vector2d ToVector(const std::array<double, 2>& a) { return {a[0], a[1]}; }

bool SameUpperOptions(const UpperLayerOptions& a, const UpperLayerOptions& b) {
  return a.dt_s == b.dt_s && a.np == b.np && a.nc == b.nc &&
         a.frozen_heading == b.frozen_heading && a.Q == b.Q && a.R == b.R && a.F == b.F &&
         a.G == b.G && a.terminal == b.terminal && a.input_min == b.input_min &&
         a.input_max == b.input_max && a.function_tolerance == b.function_tolerance &&
         a.max_iterations == b.max_iterations;
}

bool SameLowerOptions(const LowerLayerOptions& a, const LowerLayerOptions& b) {
  return a.dt_s == b.dt_s && a.prediction_substeps == b.prediction_substeps && a.np == b.np &&
         a.nc == b.nc && a.Q == b.Q && a.R == b.R &&
         a.input_min == b.input_min && a.input_max == b.input_max &&
         a.function_tolerance == b.function_tolerance && a.max_iterations == b.max_iterations;
}

// What receiver i knows about one sender j.
struct InLink {
  int sender = 0;       // 0-based
  bool active = false;  // listened to (in N_i)
  bool backup = false;  // a backup link (possibly activated)
  bool failed = false;  // declared failed: ignored for good
  int missing = 0;      // consecutive missing messages
  Message last;         // last accepted message
};

// The controller state of one vessel (both layers) plus its plant state.
struct VesselRuntime {
  VesselState plant;                  // true pose and velocity
  Eigen::Vector3d lower_nu;           // lower layer's velocity state
  Eigen::Vector2d reference;          // estimate of the reference position at t
  Eigen::Vector2d d_hat = Eigen::Vector2d::Zero();
  std::vector<Eigen::Vector3d> upper_warm;  // N_c
  std::vector<Eigen::Vector2d> lower_warm;  // lower N_c
  std::vector<Eigen::Vector3d> assumed;     // z^a(k|t), k = 0..Np
  Eigen::Vector3d predicted_next = Eigen::Vector3d::Zero();  // z*(1|t-1)
  bool has_prediction = false;
  std::vector<InLink> links;
  bool isolated = false;
  Eigen::Vector2d gust = Eigen::Vector2d::Zero();
  Message outgoing;
  UpperLayerSolution upper;
  LowerLayerSolution lower;
};

}  // namespace

UpperLayerOptions UpperOptionsFor(const Scenario& s) {
  UpperLayerOptions o;
  o.dt_s = s.dt;
  o.np = s.horizon.np;
  o.nc = s.horizon.nc;
  o.frozen_heading = s.upper.kinematics == UpperKinematics::kFrozenHeading;
  o.Q = ToVector(s.upper.Q);
  o.R = ToVector(s.upper.R);
  o.F = ToVector(s.upper.F);
  o.G = ToVector(s.upper.G);
  o.terminal = ToVector(s.upper.terminal);
  o.input_min = ToVector(s.upper.input_min);
  o.input_max = ToVector(s.upper.input_max);
  return o;
}

LowerLayerOptions LowerOptionsFor(const Scenario& s) {
  LowerLayerOptions o;
  o.dt_s = s.dt / s.lower.substeps;
  const double max_step = MakeVesselModel(s.vessel).max_prediction_step_s;
  if (max_step > 0.0) {
    o.prediction_substeps = std::max(1, static_cast<int>(std::ceil(o.dt_s / max_step - 1e-9)));
  }
  o.np = s.lower_np();
  o.nc = s.lower_nc();
  o.Q = ToVector(s.lower.Q);
  o.R = ToVector(s.lower.R);
  o.input_min = ToVector(s.lower.input_min);
  o.input_max = ToVector(s.lower.input_max);
  return o;
}

TrialWorkspace::TrialWorkspace() = default;
TrialWorkspace::~TrialWorkspace() = default;

UpperLayerSolver& TrialWorkspace::upper(const UpperLayerOptions& options) {
  if (!upper_ || !SameUpperOptions(upper_->options(), options)) {
    upper_ = std::make_unique<UpperLayerSolver>(options);
  }
  return *upper_;
}

LowerLayerSolver& TrialWorkspace::lower(const VesselModel& model,
                                        const LowerLayerOptions& options) {
  if (!lower_ || lower_->model().name != model.name ||
      !SameLowerOptions(lower_->options(), options)) {
    lower_ = std::make_unique<LowerLayerSolver>(model, options);
  }
  return *lower_;
}

struct FleetSimulation::Impl {
  const Scenario& s;
  TrialOptions options;
  AlgorithmFeatures features;
  VesselModel model;
  Topology topology;
  UpperLayerSolver* upper_solver;
  LowerLayerSolver* lower_solver;
  UpperLayerOptions upper_options;
  LowerLayerOptions lower_options;
  int n = 0;
  int np = 0;
  int t = 0;
  bool diverged = false;
  Eigen::Vector2d path_step;   // reference displacement per step
  std::vector<Eigen::Vector2d> slot_world;  // R(theta) o_i
  std::vector<VesselRuntime> v;
  std::vector<std::optional<Message>> replay_store;
  std::vector<Declaration> declarations;
  TrialResult result;
  // Scratch reused every step.
  UpperLayerProblem upper_problem;
  LowerLayerProblem lower_problem;

  Impl(const Scenario& scenario, const TrialOptions& opts, TrialWorkspace* ws)
      : s(scenario), options(opts), features(FeaturesOf(scenario.algorithm)) {
    model = MakeVesselModel(s.vessel);
    topology = BuildTopology(s.topology, s.num_vessels());
    upper_options = UpperOptionsFor(s);
    lower_options = LowerOptionsFor(s);
    upper_solver = &ws->upper(upper_options);
    lower_solver = &ws->lower(model, lower_options);
    n = s.num_vessels();
    np = s.horizon.np;
    path_step = s.reference.speed * s.dt * UnitVector(s.reference.heading);
    for (const auto& o : s.offsets) slot_world.push_back(Rotation2(s.reference.heading) * ToVector(o));
    replay_store.assign(s.faults.size(), std::nullopt);
    Initialize();
  }

  Eigen::Vector2d TrueReference(int step) const {
    return ToVector(s.reference.start) + static_cast<double>(step) * path_step;
  }

  // Before step 0 (SPEC D16): exact reference, assumed inputs nu(0) and
  // their rollout, every sender's initial message accepted.
  void Initialize() {
    v.resize(n);
    const Eigen::Vector3d uniform(s.reference.speed, 0.0, 0.0);
    for (int i = 0; i < n; ++i) {
      VesselRuntime& r = v[i];
      r.plant.pose = ToVector(s.initial_poses[i]);
      r.plant.nu = s.initial_velocities.empty() ? uniform : ToVector(s.initial_velocities[i]);
      r.lower_nu = r.plant.nu;
      r.reference = TrueReference(0);
      r.upper_warm.assign(s.horizon.nc, r.plant.nu);
      r.lower_warm.assign(lower_options.nc, EquilibriumInput(model, r.plant.nu));
      UpperRollout(upper_options, r.plant.pose, Eigen::Vector2d::Zero(), r.upper_warm, &r.assumed);
      if (s.disturbance.gust.std > 0.0) {
        Rng rng(options.seed, options.trial_index, StreamKind::kGust, i, 0);
        r.gust = s.disturbance.gust.std * Eigen::Vector2d(rng.Normal(), rng.Normal());
      }
    }
    for (int i = 0; i < n; ++i) {
      Message initial;
      initial.sent_step = -1;
      initial.pose = v[i].plant.pose;
      initial.assumed = v[i].assumed;
      initial.reference = TrueReference(0);
      v[i].outgoing = initial;
    }
    for (int i = 0; i < n; ++i) {
      for (int j : topology.senders[i]) {
        InLink l;
        l.sender = j;
        l.active = true;
        l.last = v[j].outgoing;
        v[i].links.push_back(l);
      }
      for (int j : topology.backups[i]) {
        InLink l;
        l.sender = j;
        l.backup = true;
        l.last = v[j].outgoing;
        v[i].links.push_back(l);
      }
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
    upper_problem.z_des.resize(np + 1);
    upper_problem.v_des = Eigen::Vector3d(s.reference.speed, 0.0, 0.0);
    lower_problem.nu_ref.resize(lower_options.np + 1);
  }

  void AddEvent(Event e) { result.events.push_back(std::move(e)); }

  // Step 1: the reference estimate at t, from messages accepted at t-1.
  void EstimateReference(int i) {
    VesselRuntime& r = v[i];
    if (i == 0) {
      r.reference = TrueReference(t);
      return;
    }
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    int count = 0;
    for (const InLink& l : r.links) {
      if (!l.active || l.failed) continue;
      sum += AdvancedReference(l.last, t, path_step);
      ++count;
    }
    // Without a healthy sender the vessel dead-reckons along the path.
    r.reference = count > 0 ? Eigen::Vector2d(sum / count) : Eigen::Vector2d(r.reference + path_step);
  }

  // Step 2: own prediction error and its compensation (SPEC §8.1).
  void Compensate(int i) {
    VesselRuntime& r = v[i];
    if (!features.post_verification || !r.has_prediction) return;
    const Eigen::Vector2d e = r.plant.pose.head<2>() - r.predicted_next.head<2>();
    r.d_hat += s.pv.gain * e;
  }

  // Step 3: problem F_i.
  void SolveUpper(int i) {
    VesselRuntime& r = v[i];
    UpperLayerProblem& p = upper_problem;
    p.z0 = r.plant.pose;
    p.d_hat = features.post_verification ? r.d_hat : Eigen::Vector2d::Zero();
    for (int k = 0; k <= np; ++k) {
      const Eigen::Vector2d pos = r.reference + static_cast<double>(k) * path_step + slot_world[i];
      p.z_des[k] = Eigen::Vector3d(pos.x(), pos.y(), s.reference.heading);
    }
    p.use_assumed = features.assumed_state_term;
    if (p.use_assumed) p.z_assumed = r.assumed;
    int used = 0;
    if (features.formation_term) {
      for (const InLink& l : r.links) {
        if (!l.active || l.failed) continue;
        if (static_cast<int>(p.neighbours.size()) <= used) p.neighbours.emplace_back();
        UpperNeighbour& nb = p.neighbours[used++];
        AlignedTrajectory(l.last, t, np, &nb.trajectory);
        nb.offset_difference = slot_world[i] - slot_world[l.sender];
      }
    }
    p.neighbours.resize(used);
    p.warm_start = r.upper_warm;
    if (options.observe_upper) (*options.observe_upper)(i, t, p);
    upper_solver->Solve(p, &r.upper);
    RecordSolve(r.upper.solve_us, r.upper.iterations, r.upper.status, &result.upper, i, "upper");
    result.upper.max_terminal_residual =
        std::max(result.upper.max_terminal_residual, r.upper.terminal_residual);

    // Warm start for t+1: the solution shifted by one, last input repeated.
    const int nc = static_cast<int>(r.upper.inputs.size());
    for (int k = 0; k < nc; ++k) r.upper_warm[k] = r.upper.inputs[std::min(k + 1, nc - 1)];
    r.predicted_next = r.upper.trajectory[1];
    r.has_prediction = true;

    // Step 4: assumed trajectory z^a(k|t+1) (SPEC §7.3).
    const std::vector<Eigen::Vector3d>& z = r.upper.trajectory;
    for (int k = 0; k < np; ++k) r.assumed[k] = z[k + 1];
    Eigen::Vector3d tail = z[np];
    tail.head<2>() += s.dt * Rotation2(tail.z()) * p.v_des.head<2>() + p.d_hat;
    r.assumed[np] = tail;

    // Step 5: the genuine message of step t.
    r.outgoing.sent_step = t;
    r.outgoing.pose = r.plant.pose;
    r.outgoing.assumed = r.assumed;
    r.outgoing.reference = r.reference + path_step;
  }

  void RecordSolve(double us, int iterations, SolveStatus status, LayerSolveRecord* rec, int i,
                   const char* layer) {
    rec->solve_us.push_back(us);
    rec->iterations += iterations;
    if (status == SolveStatus::kNoConvergence) ++rec->not_converged;
    if (status == SolveStatus::kFailure) {
      ++rec->failures;
      Event e;
      e.type = "solver_failure";
      e.step = t;
      e.vessel = i + 1;
      e.layer = layer;
      AddEvent(e);
    }
  }

  void Declare(int receiver, InLink* l, double residual) {
    l->failed = true;
    declarations.push_back({t, l->sender + 1, receiver + 1});
    Event e;
    e.type = "link_declared_failed";
    e.step = t;
    e.sender = l->sender + 1;
    e.receiver = receiver + 1;
    e.residual = residual;
    AddEvent(e);
  }

  // Step 6: delivery and verification on receipt (SPEC §8.2), then switching.
  void ReceiveAll(std::vector<std::vector<ResidualRecord>>* residuals) {
    const bool pv = features.post_verification;
    for (int i = 0; i < n; ++i) {
      VesselRuntime& r = v[i];
      for (InLink& l : r.links) {
        if (l.failed) continue;
        const std::optional<Message> m =
            DeliverMessage(s, l.sender + 1, i + 1, t, v[l.sender].outgoing, options.seed,
                           options.trial_index, &replay_store);
        if (!m) {
          ++l.missing;
          if (pv && l.missing >= s.pv.drop_timeout) {
            Declare(i, &l, std::numeric_limits<double>::quiet_NaN());
          }
          continue;
        }
        const Eigen::Vector3d predicted = PredictedPose(l.last, t);
        const double residual = s.pv.residual == ResidualComponents::kY
                                    ? std::abs(m->pose.y() - predicted.y())
                                    : (m->pose.head<2>() - predicted.head<2>()).norm();
        if (residuals) (*residuals)[i].push_back({l.sender + 1, residual});
        if (pv && residual >= s.pv.sigma) {
          Declare(i, &l, residual);  // discarded before anything in it is used
          continue;
        }
        l.last = *m;
        l.missing = 0;
      }
      if (pv && i != 0) SwitchIfNeeded(i);
    }
  }

  void SwitchIfNeeded(int i) {
    VesselRuntime& r = v[i];
    const bool has_healthy = std::any_of(r.links.begin(), r.links.end(),
                                         [](const InLink& l) { return l.active && !l.failed; });
    if (has_healthy) return;
    for (InLink& l : r.links) {
      if (l.backup && !l.active && !l.failed) {
        l.active = true;
        Event e;
        e.type = "backup_activated";
        e.step = t;
        e.sender = l.sender + 1;
        e.receiver = i + 1;
        AddEvent(e);
        return;
      }
    }
    if (!r.isolated) {
      r.isolated = true;
      Event e;
      e.type = "isolated";
      e.step = t;
      e.vessel = i + 1;
      AddEvent(e);
    }
  }

  double ActuatorScale(int i) const {
    double scale = 1.0;
    for (const FaultConfig& f : s.faults) {
      if (f.type == FaultType::kActuator && f.agent == i + 1 && t >= f.start && t < f.end) {
        scale *= 1.0 - f.magnitude;
      }
    }
    return scale;
  }

  Eigen::Vector2d CurrentAt(int i) const {
    return s.disturbance.current.speed * UnitVector(s.disturbance.current.direction) + v[i].gust;
  }

  // Step 7: the lower layer and the plant, to t+1.
  void LowerAndPlant(int i) {
    VesselRuntime& r = v[i];
    const Eigen::Vector3d tau_force(s.disturbance.force.surge, s.disturbance.force.sway,
                                    s.disturbance.force.yaw);
    const double scale = ActuatorScale(i);
    const bool dynamic = s.plant == Plant::kDynamic;
    const double h = lower_options.dt_s;
    const int sub = std::max(1, static_cast<int>(std::lround(h / s.integrator_step())));
    const double h_int = h / sub;
    const Eigen::Vector2d current = CurrentAt(i);
    Eigen::Vector2d first_tau = Eigen::Vector2d::Zero();
    for (int q = 0; q < s.lower.substeps; ++q) {
      LowerLayerProblem& p = lower_problem;
      p.nu0 = dynamic ? r.plant.nu : r.lower_nu;
      for (int k = 1; k <= lower_options.np; ++k) {
        int idx = 0;
        if (s.lower.reference == LowerReference::kPlan) {
          idx = static_cast<int>(std::floor((q + k - 1) * h / s.dt + 1e-9));
        }
        p.nu_ref[k] = r.upper.inputs[std::min<int>(idx, r.upper.inputs.size() - 1)];
      }
      p.nu_ref[0] = p.nu_ref[1];
      p.tau_eq = EquilibriumInput(model, p.nu_ref[1]);
      p.warm_start = r.lower_warm;
      if (options.observe_lower) (*options.observe_lower)(i, t, p);
      lower_solver->Solve(p, &r.lower);
      RecordSolve(r.lower.solve_us, r.lower.iterations, r.lower.status, &result.lower, i,
                  "lower");
      const int nc = static_cast<int>(r.lower.inputs.size());
      for (int k = 0; k < nc; ++k) r.lower_warm[k] = r.lower.inputs[std::min(k + 1, nc - 1)];
      const Eigen::Vector2d tau = scale * r.lower.first_input();
      if (q == 0) first_tau = tau;
      for (int m = 0; m < sub; ++m) {
        if (dynamic) {
          r.plant = Rk4FullStep(model, r.plant, tau, tau_force, current, h_int);
        } else {
          r.lower_nu = Rk4VelocityStep<double>(model, r.lower_nu, tau, Eigen::Vector3d::Zero(),
                                               h_int);
        }
      }
    }
    if (options.record_trace) result.vessels[i].lower_input.push_back(first_tau);
    if (!dynamic) {
      // Ideal inner loop: the upper layer's own prediction map (SPEC §4).
      const Eigen::Vector3d cmd = scale * r.upper.first_input();
      r.plant.pose.head<2>() += s.dt * (Rotation2(r.plant.pose.z()) * cmd.head<2>() + current);
      r.plant.pose.z() += s.dt * cmd.z();
      r.plant.nu = cmd;
    }
  }

  void AdvanceGusts() {
    const GustConfig& g = s.disturbance.gust;
    if (g.std <= 0.0) return;
    // Exact discretisation of the first-order Gauss-Markov process over T.
    const double a = std::exp(-s.dt / g.tau);
    const double b = g.std * std::sqrt(1.0 - a * a);
    for (int i = 0; i < n; ++i) {
      Rng rng(options.seed, options.trial_index, StreamKind::kGust, i, t + 1);
      v[i].gust = a * v[i].gust + b * Eigen::Vector2d(rng.Normal(), rng.Normal());
    }
  }

  void RecordErrors() {
    const Eigen::Vector2d ref = TrueReference(t);
    double formation = 0.0, shape = 0.0;
    bool finite = true;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d p = v[i].plant.pose.head<2>();
      finite = finite && v[i].plant.pose.allFinite() && v[i].plant.nu.allFinite();
      formation = std::max(formation, (p - (ref + slot_world[i])).norm());
      if (i > 0) {
        const Eigen::Vector2d rel = p - v[0].plant.pose.head<2>();
        shape = std::max(shape, (rel - (slot_world[i] - slot_world[0])).norm());
      }
    }
    if (!finite) formation = shape = std::numeric_limits<double>::infinity();
    result.formation_error.push_back(formation);
    result.shape_error.push_back(shape);
    if (!finite || formation > s.success.diverged) diverged = true;
  }

  bool Step() {
    if (t >= s.steps || diverged) return false;
    for (size_t fi = 0; fi < s.faults.size(); ++fi) {
      const FaultConfig& f = s.faults[fi];
      if (f.start == t || (f.end == t && f.end < s.steps)) {
        Event e;
        e.type = f.start == t ? "fault_start" : "fault_end";
        e.step = t;
        e.fault = static_cast<int>(fi);
        AddEvent(e);
      }
    }
    RecordErrors();
    if (diverged) {
      // The vessel records of this step would be non-finite or meaningless;
      // the error series ends here and the trial counts as diverged.
      result.formation_error.pop_back();
      result.shape_error.pop_back();
      ++t;
      return false;
    }
    for (int i = 0; i < n; ++i) {
      EstimateReference(i);
      Compensate(i);
    }
    for (int i = 0; i < n; ++i) SolveUpper(i);
    std::vector<std::vector<ResidualRecord>>* residuals = nullptr;
    std::vector<std::vector<ResidualRecord>> step_residuals;
    if (options.record_trace) {
      step_residuals.resize(n);
      residuals = &step_residuals;
      for (int i = 0; i < n; ++i) {
        VesselTrace& tr = result.vessels[i];
        tr.pose.push_back(v[i].plant.pose);
        tr.upper_input.push_back(v[i].upper.first_input());
      }
    }
    ReceiveAll(residuals);
    for (int i = 0; i < n; ++i) {
      if (options.record_trace) {
        result.vessels[i].velocity.push_back(s.plant == Plant::kDynamic
                                                 ? v[i].plant.nu
                                                 : Eigen::Vector3d(ActuatorScale(i) *
                                                                   v[i].upper.first_input()));
        result.vessels[i].residuals.push_back(std::move(step_residuals[i]));
        result.vessels[i].lower_output.push_back(s.plant == Plant::kDynamic ? v[i].plant.nu
                                                                            : v[i].lower_nu);
      }
      LowerAndPlant(i);
    }
    AdvanceGusts();
    ++t;
    result.steps_run = t;
    return t < s.steps;
  }

  TrialResult Finish() {
    result.metrics = ComputeTrialMetrics(s, result.formation_error, declarations, diverged);
    return std::move(result);
  }
};

FleetSimulation::FleetSimulation(const Scenario& scenario, const TrialOptions& options,
                                 TrialWorkspace* workspace)
    : impl_(std::make_unique<Impl>(scenario, options, workspace)) {}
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
