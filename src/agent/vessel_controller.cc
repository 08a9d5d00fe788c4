#include "usvdmpc/agent/vessel_controller.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "layers/solve_injection.h"
#include "usvdmpc/base/geometry.h"
#include "usvdmpc/model/kinematics.h"

namespace usvdmpc {

namespace {

Eigen::Vector2d ToVector(const std::array<double, 2>& a) { return {a[0], a[1]}; }

UpperLayerOptions UpperOptionsOf(const Scenario& s) {
  UpperLayerOptions o;
  o.dt_s = s.dt;
  o.np = s.horizon.np;
  o.nc = s.horizon.nc;
  o.frozen_heading = s.upper.kinematics == UpperKinematics::kFrozenHeading;
  o.Q = Eigen::Vector3d(s.upper.Q.data());
  o.R = Eigen::Vector3d(s.upper.R.data());
  o.F = Eigen::Vector3d(s.upper.F.data());
  o.G = Eigen::Vector3d(s.upper.G.data());
  o.terminal = Eigen::Vector3d(s.upper.terminal.data());
  o.rate = Eigen::Vector3d(s.upper.rate.data());
  o.input_min = Eigen::Vector3d(s.upper.input_min.data());
  o.input_max = Eigen::Vector3d(s.upper.input_max.data());
  o.solver = s.upper.solver;
  return o;
}

}  // namespace

UpperLayerOptions UpperOptionsFor(const Scenario& s) { return UpperOptionsOf(s); }

LowerLayerOptions LowerOptionsFor(const Scenario& s, const VesselModel& model) {
  LowerLayerOptions o;
  o.dt_s = s.dt / s.lower.substeps;
  const double max_step = model.max_prediction_step_s;
  if (max_step > 0.0) {
    o.prediction_substeps = std::max(1, static_cast<int>(std::ceil(o.dt_s / max_step - 1e-9)));
  }
  o.np = s.lower_np();
  o.nc = s.lower_nc();
  o.Q = Eigen::Vector3d(s.lower.Q.data());
  o.R = Eigen::Vector2d(s.lower.R.data());
  o.input_min = Eigen::Vector2d(s.lower.input_min.data());
  o.input_max = Eigen::Vector2d(s.lower.input_max.data());
  o.solver = s.lower.solver;
  return o;
}

ControllerContext::ControllerContext(const Scenario& s, const VesselModel& controller_model)
    : scenario(&s),
      features(FeaturesOf(s.algorithm)),
      model(&controller_model),
      upper(UpperOptionsOf(s)),
      lower(LowerOptionsFor(s, controller_model)),
      path_step(s.reference.speed * s.dt * UnitVector(s.reference.heading)),
      input_reference(s.lower.input_reference ? *s.lower.input_reference
                                              : controller_model.input_reference),
      path(ToVector(s.reference.start), s.reference.heading, s.reference.path) {
  for (const auto& o : s.offsets) {
    slot_world.push_back(Rotation2(s.reference.heading) * ToVector(o));
    offsets.push_back(ToVector(o));
  }
}

Eigen::Vector2d ControllerContext::PathShift(int from, int to) const {
  if (!curved()) return static_cast<double>(to - from) * path_step;
  return Reference(to) - Reference(from);
}

double ControllerContext::PathHeading(int step) const {
  if (!curved()) return scenario->reference.heading;
  return path.Heading(scenario->reference.speed * scenario->dt * step);
}

Eigen::Vector2d ControllerContext::Slot(int i, int step) const {
  if (!curved()) return slot_world[i];
  return Rotation2(PathHeading(step)) * offsets[i];
}

Eigen::Vector2d ControllerContext::InputReferenceFor(const Eigen::Vector3d& nu_ref) const {
  switch (input_reference) {
    case InputReference::kZero:
      return Eigen::Vector2d::Zero();
    case InputReference::kClipped:
      return EquilibriumInput(*model, nu_ref).cwiseMax(lower.input_min).cwiseMin(lower.input_max);
    case InputReference::kSteadyState:
      break;
  }
  return EquilibriumInput(*model, nu_ref);
}

Eigen::Vector2d ControllerContext::Reference(int step) const {
  if (curved()) return path.Position(scenario->reference.speed * scenario->dt * step);
  return ToVector(scenario->reference.start) + static_cast<double>(step) * path_step;
}

VesselController::VesselController(const ControllerContext& context,
                                   int index,
                                   const Eigen::Vector3d& pose,
                                   const Eigen::Vector3d& nu)
    : c_(&context), index_(index) {
  reference_ = c_->Reference(0);
  upper_warm_.assign(c_->upper.nc, nu);
  lower_warm_.assign(c_->lower.nc, c_->InputReferenceFor(nu));
  UpperRollout(c_->upper, pose, Eigen::Vector2d::Zero(), upper_warm_, &assumed_);
  outbox_.sent_step = -1;
  outbox_.pose = pose;
  outbox_.assumed = assumed_;
  outbox_.reference = c_->Reference(0);
  const int np = c_->upper.np;
  upper_problem_.z_des.resize(np + 1);
  lower_problem_.nu_ref.resize(c_->lower.np + 1);
}

void VesselController::Listen(int sender, bool backup, const Message& initial) {
  InLink l;
  l.sender = sender;
  l.active = !backup;
  l.backup = backup;
  l.last = initial;
  if (c_->features.post_verification) l.detector = MakeDetector(c_->scenario->pv);
  links_.push_back(std::move(l));
}

void VesselController::EstimateReference(int t) {
  if (index_ == 0) {
    reference_ = c_->Reference(t);
    return;
  }
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  int count = 0;
  for (const InLink& l : links_) {
    if (!l.active || l.failed) continue;
    // The relayed estimate, moved along the path from the step it was for.
    sum += c_->curved() ? Eigen::Vector2d(l.last.reference + c_->PathShift(l.last.sent_step + 1, t))
                        : AdvancedReference(l.last, t, c_->path_step);
    ++count;
  }
  // Without a healthy sender the vessel dead-reckons along the path.
  reference_ = count > 0 ? Eigen::Vector2d(sum / count)
                         : Eigen::Vector2d(reference_ + c_->PathShift(t - 1, t));
}

void VesselController::Compensate(const Eigen::Vector3d& measured_pose) {
  if (!c_->features.post_verification || !has_prediction_) return;
  // e_i(t) = pos(z_i(t)) - pos(z_i*(1|t-1)); d_hat <- d_hat + kappa e_i(t).
  const Eigen::Vector2d e = measured_pose.head<2>() - predicted_next_.head<2>();
  d_hat_ += c_->scenario->pv.gain * e;
}

const UpperLayerSolution& VesselController::Plan(int t,
                                                 const Eigen::Vector3d& measured_pose,
                                                 const Eigen::Vector3d& measured_nu,
                                                 UpperLayerSolver* solver,
                                                 TrialHooks* hooks) {
  const Scenario& s = *c_->scenario;
  const int np = c_->upper.np;
  UpperLayerProblem& p = upper_problem_;
  p.z0 = measured_pose;
  p.u_prev = measured_nu;
  p.d_hat = c_->features.post_verification ? d_hat_ : Eigen::Vector2d::Zero();
  // z_des(k): the reference estimate advanced k steps along the path, plus
  // the slot as the path turns it (on the straight line: the fixed slot and
  // heading). V_des is the slot's own velocity in a steady turn of the path's
  // curvature kappa at t: surge speed (1 - kappa o_y), yaw rate speed kappa
  // ((speed, 0, 0) on a straight piece).
  for (int k = 0; k <= np; ++k) {
    const Eigen::Vector2d pos = reference_ + c_->PathShift(t, t + k) + c_->Slot(index_, t + k);
    p.z_des[k] = Eigen::Vector3d(pos.x(), pos.y(), c_->PathHeading(t + k));
  }
  const double kappa = c_->path.Curvature(s.reference.speed * s.dt * t);
  p.v_des = Eigen::Vector3d(s.reference.speed * (1.0 - kappa * c_->offsets[index_].y()), 0.0,
                            s.reference.speed * kappa);
  p.use_assumed = c_->features.assumed_state_term;
  if (p.use_assumed) p.z_assumed = assumed_;
  int used = 0;
  if (c_->features.formation_term) {
    for (const InLink& l : links_) {
      if (!l.active || l.failed) continue;
      if (static_cast<int>(p.neighbours.size()) <= used) p.neighbours.emplace_back();
      UpperNeighbour& nb = p.neighbours[used++];
      AlignedTrajectory(l.last, t, np, &nb.trajectory);
      if (!c_->curved()) {
        nb.offset_difference = c_->slot_world[index_] - c_->slot_world[l.sender];
      } else {
        // On a curved path the slots' difference turns with the path over
        // the horizon: it is folded into the neighbour's trajectory,
        // z(k) - (z_j(k) + o_i(t+k) - o_j(t+k)).
        for (int k = 0; k <= np; ++k) {
          nb.trajectory[k].head<2>() += c_->Slot(index_, t + k) - c_->Slot(l.sender, t + k);
        }
        nb.offset_difference.setZero();
      }
    }
  }
  p.neighbours.resize(used);
  p.warm_start = upper_warm_;
  if (hooks == nullptr) {
    solver->Solve(p, &upper_);
  } else {
    hooks->OnUpperProblem(index_, t, p);
    internal::SolveInjection::Solve(solver, p, &upper_, hooks->OnSolve(Layer::kUpper, index_, t));
  }

  // Warm start for t+1: the solution shifted by one, last input repeated.
  const int nc = static_cast<int>(upper_.inputs.size());
  for (int k = 0; k < nc; ++k) upper_warm_[k] = upper_.inputs[std::min(k + 1, nc - 1)];
  predicted_next_ = upper_.trajectory[1];
  has_prediction_ = true;

  // SPEC §7.3: z^a(k|t+1) = z*(k+1|t), the tail extended by the map with V_des.
  const std::vector<Eigen::Vector3d>& z = upper_.trajectory;
  for (int k = 0; k < np; ++k) assumed_[k] = z[k + 1];
  assumed_[np] = KinematicStep(z[np], p.v_des, z[np].z(), s.dt, p.d_hat);

  // SPEC §6.2 step 5: the genuine message of step t.
  outbox_.sent_step = t;
  outbox_.pose = measured_pose;
  outbox_.assumed = assumed_;
  outbox_.reference = reference_ + c_->PathShift(t, t + 1);
  return upper_;
}

Declaration VesselController::Declare(int t, InLink* l, double residual) {
  l->failed = true;
  Declaration d;
  d.step = t;
  d.sender = l->sender;
  d.receiver = index_;
  d.residual = residual;
  if (std::isfinite(residual)) d.statistic = l->detector->statistic();
  return d;
}

VesselController::Receipt VesselController::Receive(int t,
                                                    size_t link,
                                                    const std::optional<Message>& m) {
  InLink& l = links_[link];
  const bool pv = c_->features.post_verification;
  const PvConfig& config = c_->scenario->pv;
  Receipt receipt;
  if (!m) {
    ++l.missing;
    if (pv && l.missing >= config.drop_timeout) {
      receipt.declaration = Declare(t, &l, std::numeric_limits<double>::quiet_NaN());
    }
    return receipt;
  }
  // r_ij(s) = |pos(z_j(s)) - pos(z~_j^a(0|s))|, the reported pose against
  // what j's last accepted message predicted for the step s the message was
  // sent at: s = t without latency, earlier for a late message.
  const Eigen::Vector3d predicted = PredictedPose(l.last, m->sent_step);
  const double residual = config.residual == ResidualComponents::kY
                              ? std::abs(m->pose.y() - predicted.y())
                              : (m->pose.head<2>() - predicted.head<2>()).norm();
  receipt.residual = residual;
  if (pv && l.detector->Observe(residual)) {
    receipt.declaration = Declare(t, &l, residual);  // discarded before anything in it is used
    return receipt;
  }
  l.last = *m;
  l.missing = 0;
  return receipt;
}

bool VesselController::IsNewer(size_t link, const Message& m) const {
  return m.sent_step > links_[link].last.sent_step;
}

bool VesselController::HasHealthySender() const {
  return index_ == 0 || std::any_of(links_.begin(), links_.end(),
                                    [](const InLink& l) { return l.active && !l.failed; });
}

void VesselController::SwitchIfNeeded(int t, EventLog* events) {
  if (!c_->features.post_verification || index_ == 0) return;
  if (HasHealthySender()) return;
  for (InLink& l : links_) {
    if (l.backup && !l.active && !l.failed) {
      l.active = true;
      Event e;
      e.type = EventType::kBackupActivated;
      e.step = t;
      e.sender = l.sender;
      e.receiver = index_;
      events->push_back(e);
      return;
    }
  }
  if (!isolated_) {
    isolated_ = true;
    Event e;
    e.type = EventType::kIsolated;
    e.step = t;
    e.vessel = index_;
    events->push_back(e);
  }
}

const LowerLayerSolution& VesselController::Control(int t,
                                                    int q,
                                                    const Eigen::Vector3d& measured_nu,
                                                    LowerLayerSolver* solver,
                                                    TrialHooks* hooks) {
  const Scenario& s = *c_->scenario;
  const double h = c_->lower.dt_s;
  LowerLayerProblem& p = lower_problem_;
  p.nu0 = measured_nu;
  // nu_ref(k): u*(0|t) (SPEC §10), or the plan's input for the period that
  // lower step q + k - 1 falls in (`lower.reference: "plan"`).
  for (int k = 1; k <= c_->lower.np; ++k) {
    int idx = 0;
    if (s.lower.reference == LowerReference::kPlan) {
      idx = static_cast<int>(std::floor((q + k - 1) * h / s.dt + 1e-9));
    }
    p.nu_ref[k] = upper_.inputs[std::min<int>(idx, upper_.inputs.size() - 1)];
  }
  p.nu_ref[0] = p.nu_ref[1];
  p.tau_eq = c_->InputReferenceFor(p.nu_ref[1]);
  p.warm_start = lower_warm_;
  if (hooks == nullptr) {
    solver->Solve(p, &lower_);
  } else {
    hooks->OnLowerProblem(index_, t, p);
    internal::SolveInjection::Solve(solver, p, &lower_, hooks->OnSolve(Layer::kLower, index_, t));
  }
  const int nc = static_cast<int>(lower_.inputs.size());
  for (int k = 0; k < nc; ++k) lower_warm_[k] = lower_.inputs[std::min(k + 1, nc - 1)];
  return lower_;
}

}  // namespace usvdmpc
