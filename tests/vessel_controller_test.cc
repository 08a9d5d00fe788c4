// One vessel's controller on its own (agent/vessel_controller.h, SPEC §6.2
// steps 2-6, §7.3, §8): the residual of a hand-made message, detection when
// it reaches σ, the drop timeout, switching to backups and isolation, the
// assumed trajectory it sends, and the compensation d_hat it plans with.
// Vessels are 0-based indices here.
#include <cmath>
#include <optional>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "usvdmpc/agent/vessel_controller.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/model/kinematics.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {
namespace {

using nlohmann::json;

// The paper's scenario (DMPC-PV, threshold detector) with `changes` on top.
struct Fixture {
  explicit Fixture(json changes = json::object())
      : scenario(ScenarioFromJson(changes, "test")),
        model(MakeVesselModel(scenario.vessel)),
        context(scenario, model) {}
  Scenario scenario;
  VesselModel model;
  ControllerContext context;
};

const Eigen::Vector3d kPredicted(5.0, 5.0, 0.0);

// A message sent at `sent_step` whose assumed trajectory predicts
// kPredicted at every step, reporting `pose`.
Message MessageAt(int sent_step, const Eigen::Vector3d& pose) {
  Message m;
  m.sent_step = sent_step;
  m.pose = pose;
  m.assumed.assign(6, kPredicted);
  return m;
}

// Vessel 4 (index 3) listening to vessel 2 (index 1) and, as backups, to 5
// and 3 (indices 4 and 2), every link with its initial message accepted.
VesselController Follower(const Fixture& f) {
  VesselController c(f.context, 3, Eigen::Vector3d(2.0, 10.0, 1.0), Eigen::Vector3d(1, 0, 0));
  c.Listen(1, false, MessageAt(-1, kPredicted));
  c.Listen(4, true, MessageAt(-1, kPredicted));
  c.Listen(2, true, MessageAt(-1, kPredicted));
  return c;
}

TEST(VesselControllerTest, TheResidualIsTheReportedPoseAgainstTheLastPrediction) {
  const Fixture f(json{{"pv", {{"sigma", 1.0}}}});
  VesselController c = Follower(f);
  const VesselController::Receipt got =
      c.Receive(0, 0, MessageAt(0, kPredicted + Eigen::Vector3d(0.3, -0.4, 2.0)));
  ASSERT_TRUE(got.residual.has_value());
  EXPECT_NEAR(*got.residual, 0.5, 1e-12);  // positions only: the heading is not compared
  EXPECT_FALSE(got.declaration.has_value());
  EXPECT_EQ(c.links()[0].last.sent_step, 0);  // accepted
  EXPECT_FALSE(c.links()[0].failed);

  // `pv.residual: "y"` compares y alone.
  const Fixture fy(json{{"pv", {{"sigma", 1.0}, {"residual", "y"}}}});
  VesselController cy = Follower(fy);
  EXPECT_NEAR(*cy.Receive(0, 0, MessageAt(0, kPredicted + Eigen::Vector3d(0.3, -0.4, 0.0)))
                   .residual,
              0.4, 1e-12);
}

TEST(VesselControllerTest, AResidualThatReachesSigmaDeclaresTheLinkAndIsDiscarded) {
  const Fixture f(json{{"pv", {{"sigma", 0.5}}}});
  VesselController c = Follower(f);
  // Just below σ: accepted.
  EXPECT_FALSE(
      c.Receive(3, 0, MessageAt(3, kPredicted + Eigen::Vector3d(0.49, 0.0, 0.0))).declaration);
  EXPECT_EQ(c.links()[0].last.sent_step, 3);
  // At σ: declared, with the residual and the statistic it tripped.
  const VesselController::Receipt got =
      c.Receive(4, 0, MessageAt(4, kPredicted + Eigen::Vector3d(0.0, 0.5, 0.0)));
  ASSERT_TRUE(got.declaration.has_value());
  EXPECT_EQ(got.declaration->step, 4);
  EXPECT_EQ(got.declaration->sender, 1);
  EXPECT_EQ(got.declaration->receiver, 3);
  EXPECT_NEAR(got.declaration->residual, 0.5, 1e-12);
  EXPECT_NEAR(got.declaration->statistic, 0.5, 1e-12);  // the threshold test's statistic is r
  EXPECT_TRUE(c.links()[0].failed);
  EXPECT_EQ(c.links()[0].last.sent_step, 3);  // the corrupted message was not kept
}

TEST(VesselControllerTest, WithoutPostVerificationNothingIsDeclared) {
  const Fixture f(json{{"algorithm", "dmpc_no_pv"}, {"pv", {{"sigma", 0.5}}}});
  VesselController c = Follower(f);
  const VesselController::Receipt got =
      c.Receive(4, 0, MessageAt(4, kPredicted + Eigen::Vector3d(3.0, 0.0, 0.0)));
  EXPECT_NEAR(*got.residual, 3.0, 1e-12);
  EXPECT_FALSE(got.declaration);
  EXPECT_FALSE(c.Receive(5, 0, std::nullopt).declaration);  // nor a drop
  EXPECT_FALSE(c.links()[0].failed);
}

TEST(VesselControllerTest, MissingMessagesDeclareAtTheDropTimeout) {
  const Fixture f(json{{"pv", {{"drop_timeout", 2}}}});
  VesselController c = Follower(f);
  EXPECT_FALSE(c.Receive(0, 0, std::nullopt).declaration);
  const VesselController::Receipt got = c.Receive(1, 0, std::nullopt);
  ASSERT_TRUE(got.declaration.has_value());
  EXPECT_EQ(got.declaration->step, 1);
  EXPECT_TRUE(std::isnan(got.declaration->residual));  // nothing was verified
  EXPECT_TRUE(std::isnan(got.declaration->statistic));
  EXPECT_FALSE(got.residual.has_value());
}

TEST(VesselControllerTest, SwitchingActivatesTheNextHealthyBackupThenIsolates) {
  const Fixture f(json{{"pv", {{"sigma", 0.5}}}});
  VesselController c = Follower(f);
  EventLog events;
  c.SwitchIfNeeded(0, &events);  // a healthy active sender: nothing to do
  EXPECT_TRUE(events.empty());

  const Message bad = MessageAt(1, kPredicted + Eigen::Vector3d(1.0, 0.0, 0.0));
  ASSERT_TRUE(c.Receive(1, 0, bad).declaration);
  c.SwitchIfNeeded(1, &events);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].type, EventType::kBackupActivated);
  EXPECT_EQ(events[0].step, 1);
  EXPECT_EQ(events[0].sender, 4);  // the first backup listed
  EXPECT_EQ(events[0].receiver, 3);
  EXPECT_TRUE(c.links()[1].active);
  EXPECT_FALSE(c.links()[2].active);
  EXPECT_TRUE(c.HasHealthySender());

  const Eigen::Vector3d off(1.0, 0.0, 0.0);
  ASSERT_TRUE(c.Receive(2, 1, MessageAt(2, kPredicted + off)).declaration);
  c.SwitchIfNeeded(2, &events);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[1].sender, 2);
  EXPECT_TRUE(c.links()[2].active);

  ASSERT_TRUE(c.Receive(3, 2, MessageAt(3, kPredicted + off)).declaration);
  c.SwitchIfNeeded(3, &events);
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[2].type, EventType::kIsolated);
  EXPECT_EQ(events[2].vessel, 3);
  EXPECT_TRUE(c.isolated());
  EXPECT_FALSE(c.HasHealthySender());
  c.SwitchIfNeeded(4, &events);  // isolated once
  EXPECT_EQ(events.size(), 3u);
}

TEST(VesselControllerTest, TheLeaderNeedsNoSender) {
  const Fixture f;
  VesselController leader(f.context, 0, Eigen::Vector3d(2.0, 8.0, 1.0), Eigen::Vector3d(1, 0, 0));
  EXPECT_TRUE(leader.HasHealthySender());
  EventLog events;
  leader.SwitchIfNeeded(0, &events);
  EXPECT_TRUE(events.empty());
  EXPECT_FALSE(leader.isolated());
}

// The tail of the assumed trajectory: the plan's last pose advanced by the
// map with V_des and d_hat, the displacement per step the plan expects.
Eigen::Vector2d TailDisplacement(const Fixture& f, const UpperLayerSolution& plan,
                                 const Message& sent) {
  const int np = f.context.upper.np;
  const Eigen::Vector3d& last = plan.trajectory[np];
  const Eigen::Vector3d v_des(f.scenario.reference.speed, 0.0, 0.0);  // the straight line
  const Eigen::Vector3d undisturbed =
      KinematicStep(last, v_des, last.z(), f.scenario.dt, Eigen::Vector2d::Zero());
  return (sent.assumed[np] - undisturbed).head<2>();
}

TEST(VesselControllerTest, TheMessageCarriesThePlanShiftedByOneAndCompensationMovesItsTail) {
  const Fixture f(json{{"pv", {{"gain", 0.5}}}});
  const Eigen::Vector3d pose(2.0, 10.0, 1.0), nu(1.0, 0.0, 0.0);
  VesselController c(f.context, 3, pose, nu);
  c.Listen(1, false, MessageAt(-1, kPredicted));
  UpperLayerSolver solver(f.context.upper);
  const int np = f.context.upper.np;

  c.EstimateReference(0);
  c.Compensate(pose);  // no prediction yet: nothing to compensate
  const UpperLayerSolution first = c.Plan(0, pose, nu, &solver, nullptr);
  const Message& sent = c.outbox();
  EXPECT_EQ(sent.sent_step, 0);
  EXPECT_EQ(sent.pose, pose);
  ASSERT_EQ(static_cast<int>(sent.assumed.size()), np + 1);
  // z^a(k|1) = z*(k+1|0) (SPEC §7.3).
  for (int k = 0; k < np; ++k) EXPECT_EQ(sent.assumed[k], first.trajectory[k + 1]) << k;
  EXPECT_NEAR(TailDisplacement(f, first, sent).norm(), 0.0, 1e-12);
  EXPECT_EQ(c.command(), first.inputs[0]);

  // Step 1: the vessel is measured off the plan's z*(1|0) by e; with gain
  // 0.5, d_hat = 0.5 e, which the tail of the next message carries.
  const Eigen::Vector3d e(0.2, -0.1, 0.0);
  const Eigen::Vector3d measured = first.trajectory[1] + e;
  c.EstimateReference(1);
  c.Compensate(measured);
  const UpperLayerSolution second = c.Plan(1, measured, nu, &solver, nullptr);
  const Eigen::Vector2d d_hat = TailDisplacement(f, second, c.outbox());
  EXPECT_NEAR((d_hat - 0.5 * e.head<2>()).norm(), 0.0, 1e-9) << d_hat.transpose();
}

}  // namespace
}  // namespace usvdmpc
