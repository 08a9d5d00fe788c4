// The controller of one vessel: everything the vessel believes and decides
// (paper §3-§4, SPEC §6.2 steps 1-7 from its own point of view). It sees only
// its own measurement and the messages delivered to it, and returns its
// command, its thrust and its outgoing message; the plant and the network
// are elsewhere (plant.h, network.h) and FleetSimulation orders the steps.
//
// The paper's equations that live here:
//   reference estimate (SPEC §6.2 step 1)   EstimateReference
//   compensation e_i, d_hat (SPEC §8.1)     Compensate
//   problem F_i (SPEC §7)                   Plan (the cost: upper_layer.h)
//   assumed trajectory (SPEC §7.3)          Plan
//   verification r_ij (SPEC §8.2)           Receive (the test: detector.h)
//   switching to backups (SPEC §8.2)        SwitchIfNeeded
//   problem P_i (SPEC §10)                  Control (the cost: lower_layer.h)
//
// Vessels are 0-based indices throughout (model/vessel_id.h): the
// controller's own index, its links' senders, and the events and
// declarations it reports.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "usvdmpc/agent/detector.h"
#include "usvdmpc/agent/events.h"
#include "usvdmpc/agent/trial_hooks.h"
#include "usvdmpc/layers/lower_layer.h"
#include "usvdmpc/net/network.h"
#include "usvdmpc/model/scenario.h"
#include "usvdmpc/layers/upper_layer.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {

// The layer options a scenario gives (SPEC §7, §10); the lower layer's
// prediction step also depends on the controller's vessel model.
UpperLayerOptions UpperOptionsFor(const Scenario& scenario);
LowerLayerOptions LowerOptionsFor(const Scenario& scenario, const VesselModel& model);

// What every controller of a trial shares, read-only.
struct ControllerContext {
  const Scenario* scenario = nullptr;
  AlgorithmFeatures features;
  const VesselModel* model = nullptr;  // the model both layers predict with
  UpperLayerOptions upper;
  LowerLayerOptions lower;
  Eigen::Vector2d path_step = Eigen::Vector2d::Zero();  // reference displacement per step
  std::vector<Eigen::Vector2d> slot_world;              // R(theta) o_i
  InputReference input_reference = InputReference::kSteadyState;  // the lower cost's tau_eq
  // `reference.path`: the segments and arcs (straight() on the paper's line,
  // where every quantity below is the straight-line formula, unchanged).
  ReferencePath path;
  std::vector<Eigen::Vector2d> offsets;  // o_i, path frame

  ControllerContext(const Scenario& s, const VesselModel& controller_model);
  bool curved() const { return !path.straight(); }
  // The reference position at a step, as the leader knows it (SPEC D15).
  Eigen::Vector2d Reference(int step) const;
  // Where the reference moves from step `from` to step `to` along the path.
  Eigen::Vector2d PathShift(int from, int to) const;
  // The path's heading at a step, and slot i there: R(heading) o_i.
  double PathHeading(int step) const;
  Eigen::Vector2d Slot(int i, int step) const;
  // tau_eq for a velocity reference under the reading in force (SPEC §10).
  Eigen::Vector2d InputReferenceFor(const Eigen::Vector3d& nu_ref) const;
};

// What receiver i knows about one sender j (SPEC §8.2).
struct InLink {
  int sender = 0;       // 0-based
  bool active = false;  // listened to (in N_i)
  bool backup = false;  // a backup link (possibly activated)
  bool failed = false;  // declared failed: ignored for good
  int missing = 0;      // consecutive missing messages
  Message last;         // last accepted message
  std::unique_ptr<Detector> detector;
};

class VesselController {
 public:
  // Initialization before step 0 (SPEC D16): exact reference, assumed inputs
  // nu(0) and their rollout from pose(0), which is also the first message.
  VesselController(const ControllerContext& context,
                   int index,
                   const Eigen::Vector3d& pose,
                   const Eigen::Vector3d& nu);

  // Adds the link from `sender` (0-based) with that sender's initial
  // message already accepted; active links first, then backups in order.
  void Listen(int sender, bool backup, const Message& initial);

  // SPEC §6.2 step 1: the estimate of the reference position at t.
  void EstimateReference(int t);
  // Step 2 (SPEC §8.1): e_i(t) and d_hat from the measured pose.
  void Compensate(const Eigen::Vector3d& measured_pose);
  // Steps 3-5: problem F_i, the assumed trajectory z^a(.|t+1) and the
  // message of step t. `hooks` (may be null) sees the problem and may
  // inject a fault into its solve (trial_hooks.h).
  const UpperLayerSolution& Plan(int t,
                                 const Eigen::Vector3d& measured_pose,
                                 const Eigen::Vector3d& measured_nu,
                                 UpperLayerSolver* solver,
                                 TrialHooks* hooks = nullptr);
  // What one receipt did: the residual the message was verified with, if
  // one was computed, and the link's declaration, if the receipt (a tripped
  // detector or the drop timeout) declared it failed; the caller logs the
  // declaration and hands it to the metrics.
  struct Receipt {
    std::optional<double> residual;
    std::optional<Declaration> declaration;
  };
  // Step 6: a message from links()[link] that arrives at t (nullopt: nothing
  // new arrived), verified against what the last accepted message predicted
  // for the message's sent_step (t without latency).
  Receipt Receive(int t, size_t link, const std::optional<Message>& message);
  // True when m was sent after the last message accepted on links()[link]:
  // only such a message is verified; an older one, overtaken by a later-sent
  // one, is discarded unverified (network latency).
  bool IsNewer(size_t link, const Message& m) const;
  // After every message of step t: a follower without a healthy active
  // sender activates its next healthy backup, or is isolated.
  void SwitchIfNeeded(int t, EventLog* events);
  // Step 7: problem P_i for lower period q of step t from the velocity the
  // lower layer measures; the thrust to apply is solution.first_input().
  // `hooks` as in Plan.
  const LowerLayerSolution& Control(int t,
                                    int q,
                                    const Eigen::Vector3d& measured_nu,
                                    LowerLayerSolver* solver,
                                    TrialHooks* hooks = nullptr);

  int index() const { return index_; }
  const Message& outbox() const { return outbox_; }
  // u*(0|t), the velocity command of the current step.
  const Eigen::Vector3d& command() const { return upper_.first_input(); }
  // tau*(0), the thrust of the last lower-layer solve.
  const Eigen::Vector2d& thrust() const { return lower_.first_input(); }
  const std::vector<InLink>& links() const { return links_; }
  bool isolated() const { return isolated_; }
  // An active link not declared failed (the leader needs none).
  bool HasHealthySender() const;

 private:
  Declaration Declare(int t, InLink* link, double residual);

  const ControllerContext* c_;
  int index_ = 0;                       // 0-based; 0 is the leader
  Eigen::Vector2d reference_;           // estimate of the reference position at t
  Eigen::Vector2d d_hat_ = Eigen::Vector2d::Zero();
  std::vector<Eigen::Vector3d> upper_warm_;  // N_c
  std::vector<Eigen::Vector2d> lower_warm_;  // lower N_c
  std::vector<Eigen::Vector3d> assumed_;     // z^a(k|t), k = 0..Np
  Eigen::Vector3d predicted_next_ = Eigen::Vector3d::Zero();  // z*(1|t-1)
  bool has_prediction_ = false;
  std::vector<InLink> links_;
  bool isolated_ = false;
  Message outbox_;
  UpperLayerProblem upper_problem_;
  LowerLayerProblem lower_problem_;
  UpperLayerSolution upper_;
  LowerLayerSolution lower_;
};

}  // namespace usvdmpc
