// End-to-end: the paper's qualitative claims (issue 2, SPEC §2 D9, D14),
// run as a user would run the shipped scenario files.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc {
namespace {

std::string Experiment(const std::string& name) {
  return std::string(USVDMPC_SOURCE_DIR) + "/experiments/" + name;
}

TrialResult RunExperiment(const std::string& file, const std::vector<std::string>& sets = {}) {
  const Scenario s = LoadScenario(Experiment(file), sets);
  TrialWorkspace ws;
  return RunTrial(s, TrialOptions{}, &ws);
}

std::vector<Event> Declarations(const TrialResult& r) {
  std::vector<Event> out;
  for (const Event& e : r.events) {
    if (e.type == EventType::kLinkDeclaredFailed) out.push_back(e);
  }
  return out;
}

TEST(PaperTest, NominalFormationConvergesWithinBounds) {
  const TrialResult r = RunExperiment("paper.json");
  ASSERT_EQ(r.formation_error.size(), 50u);
  for (int t = 20; t < 50; ++t) EXPECT_LT(r.formation_error[t], 0.1) << "step " << t;
  EXPECT_LT(r.formation_error.back(), 0.01);
  for (const VesselTrace& v : r.vessels) {
    for (const Eigen::Vector3d& u : v.upper_input) EXPECT_LE(u.cwiseAbs().maxCoeff(), 2.0 + 1e-12);
    for (const Eigen::Vector2d& tau : v.lower_input) {
      EXPECT_LE(tau.cwiseAbs().maxCoeff(), 1.0 + 1e-12);
    }
  }
  EXPECT_TRUE(Declarations(r).empty());
  EXPECT_TRUE(r.metrics.success);
  EXPECT_EQ(r.upper.failures, 0);
  EXPECT_EQ(r.lower.failures, 0);
}

TEST(PaperTest, PostVerificationDetectsBothLinkFaultsAndSwitchesToBackups) {
  const TrialResult r = RunExperiment("paper_faults.json");
  const std::vector<Event> declared = Declarations(r);
  ASSERT_EQ(declared.size(), 2u);
  // Vessels are 0-based in a TrialResult: the links 2 -> 4 and 3 -> 6.
  EXPECT_EQ(declared[0].sender, 1);
  EXPECT_EQ(declared[0].receiver, 3);
  EXPECT_TRUE(declared[0].step == 17 || declared[0].step == 18) << declared[0].step;
  EXPECT_EQ(declared[1].sender, 2);
  EXPECT_EQ(declared[1].receiver, 5);
  EXPECT_TRUE(declared[1].step == 30 || declared[1].step == 31) << declared[1].step;
  std::vector<std::pair<int, int>> backups;
  for (const Event& e : r.events) {
    if (e.type == EventType::kBackupActivated) backups.emplace_back(e.sender, e.receiver);
  }
  EXPECT_EQ(backups, (std::vector<std::pair<int, int>>{{4, 3}, {4, 5}}));  // 5 -> 4, 5 -> 6
  ASSERT_EQ(r.metrics.faults.size(), 2u);
  for (const FaultMetrics& f : r.metrics.faults) {
    EXPECT_TRUE(f.detected);
    EXPECT_LT(f.peak_formation_error, 0.5);
    ASSERT_TRUE(f.recovery_steps.has_value());
    EXPECT_LE(*f.recovery_steps, 6);
  }
  EXPECT_EQ(r.metrics.false_alarms, 0);
  EXPECT_TRUE(r.metrics.success);
}

class WithoutPostVerification : public ::testing::TestWithParam<const char*> {};

TEST_P(WithoutPostVerification, LosesTheFormationUnderTheLinkFault) {
  const TrialResult r = RunExperiment("paper_faults.json", {std::string("algorithm=") + GetParam()});
  EXPECT_TRUE(Declarations(r).empty());
  for (int t = 20; t <= 29; ++t) EXPECT_GT(r.formation_error[t], 0.5) << "step " << t;
  EXPECT_FALSE(r.metrics.success);
}

INSTANTIATE_TEST_SUITE_P(Algorithms2And3, WithoutPostVerification,
                         ::testing::Values("dmpc_no_pv", "decentralized"));

TEST(PaperTest, DetectionFiresAtSigmaAndNotBelow) {
  // In the kinematic plant a genuine message matches its prediction to
  // rounding, so the residual of a biased message is the bias itself.
  for (double delta : {1e-9, -1e-9}) {
    char magnitude[32];
    std::snprintf(magnitude, sizeof magnitude, "%.12f", 0.5 + delta);
    const TrialResult r = RunExperiment("paper_faults.json", {std::string("faults[0].magnitude=") + magnitude,
                                                    "faults[1].magnitude=0.1", "pv.sigma=0.5"});
    const bool fired = !Declarations(r).empty();
    EXPECT_EQ(fired, delta > 0) << "bias " << magnitude;
  }
}

TEST(PaperTest, DynamicPlantRunsThroughTheVesselDynamics) {
  const TrialResult kinematic = RunExperiment("paper.json");
  const TrialResult dynamic = RunExperiment("paper.json", {"plant=dynamic"});
  ASSERT_EQ(dynamic.formation_error.size(), 50u);
  EXPECT_EQ(dynamic.lower.failures, 0);
  // The paper's heavy vessel cannot follow the kinematic commands (D14): the
  // trajectories differ from the ideal inner loop by far more than rounding.
  double largest = 0.0;
  for (int t = 0; t < 50; ++t) {
    largest = std::max(largest, (dynamic.vessels[1].pose[t] - kinematic.vessels[1].pose[t]).norm());
  }
  EXPECT_GT(largest, 0.1);
  for (const VesselTrace& v : dynamic.vessels) {
    for (const Eigen::Vector2d& tau : v.lower_input) {
      EXPECT_LE(tau.cwiseAbs().maxCoeff(), 1.0 + 1e-12);
    }
  }
}

}  // namespace
}  // namespace usvdmpc
