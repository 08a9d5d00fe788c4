// A Scenario built in code, not read from a file, cannot crash a trial:
// FleetSimulation refuses what would take it out of range (IsRunnable) with
// std::invalid_argument naming the field, and the layer options it derives
// are checked by the layers' constructors.
#include <gtest/gtest.h>

#include <functional>
#include <stdexcept>
#include <string>

#include "usvdmpc/sim/simulation.h"

namespace usvdmpc {
namespace {

// The message RunTrial throws for `s` ("" if it runs).
std::string Refusal(const Scenario& s) {
  TrialWorkspace workspace;
  try {
    RunTrial(s, TrialOptions{}, &workspace);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

::testing::AssertionResult Contains(const std::string& text, const std::string& part) {
  if (text.find(part) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "\"" << text << "\" lacks \"" << part << "\"";
}

Scenario Short() {
  Scenario s;
  s.steps = 3;
  return s;
}

TEST(TrialChecksTest, TheDefaultScenarioRuns) {
  std::string error;
  EXPECT_TRUE(IsRunnable(Short(), &error)) << error;
  EXPECT_EQ(Refusal(Short()), "");
}

TEST(TrialChecksTest, SizesAndStepsOutOfRangeAreRefusedByName) {
  Scenario s = Short();
  s.steps = 0;
  EXPECT_TRUE(Contains(Refusal(s), "Scenario.steps = 0: must be >= 1"));
  s = Short();
  s.initial_poses.pop_back();
  EXPECT_TRUE(Contains(Refusal(s),
                       "Scenario.initial_poses.size() = 5: must be the number of "
                       "vessels, 6"));
  s = Short();
  s.offsets.clear();
  EXPECT_TRUE(Contains(Refusal(s), "Scenario.offsets.size() = 0"));
  s = Short();
  s.initial_velocities = {{1, 0, 0}};
  EXPECT_TRUE(Contains(Refusal(s), "Scenario.initial_velocities.size() = 1"));
  s = Short();
  s.dt = 0.0;
  EXPECT_TRUE(Contains(Refusal(s), "Scenario.dt = 0"));
  s = Short();
  s.lower.substeps = 0;
  EXPECT_TRUE(Contains(Refusal(s), "Scenario.lower.substeps = 0"));
  std::string error;
  EXPECT_FALSE(IsRunnable(s, &error));
  EXPECT_FALSE(IsRunnable(s, nullptr));
  EXPECT_EQ(error, Refusal(s));
}

TEST(TrialChecksTest, HorizonsOutOfRangeAreRefusedByName) {
  for (int nc : {0, 21, 25, -1}) {
    Scenario s = Short();
    s.horizon.np = 30;
    s.horizon.nc = nc;
    EXPECT_TRUE(Contains(Refusal(s), "Scenario.horizon.nc = " + std::to_string(nc)));
  }
  Scenario s = Short();
  s.horizon.np = 0;
  EXPECT_TRUE(Contains(Refusal(s), "Scenario.horizon.np = 0"));
  // The lower layer's own horizon and bounds reach its constructor's check.
  s = Short();
  s.lower.nc = 25;
  EXPECT_TRUE(Contains(Refusal(s), "LowerLayerOptions.nc = 25"));
  s = Short();
  s.upper.Q[0] = -1.0;
  EXPECT_TRUE(Contains(Refusal(s), "UpperLayerOptions.Q[0] = -1"));
}

TEST(TrialChecksTest, IdsOutsideTheFleetAreRefusedByName) {
  Scenario s = Short();
  FaultConfig actuator;
  actuator.type = FaultType::kActuator;
  actuator.agent = 7;
  s.faults = {actuator};
  EXPECT_TRUE(Contains(Refusal(s), "Scenario.faults[0].agent = 7: must be a vessel id in 1..6"));
  FaultConfig bias;
  bias.type = FaultType::kBias;
  bias.link = {1, 0};
  s.faults = {bias};
  EXPECT_TRUE(Contains(Refusal(s), "Scenario.faults[0].link[1] = 0"));
  s = Short();
  LinkNetworkConfig link;
  link.link = {9, 2};
  s.network.links = {link};
  EXPECT_TRUE(Contains(Refusal(s), "Scenario.network.links[0].link[0] = 9"));
  s = Short();
  VesselClassConfig c;
  c.ids = {2, 8};
  c.vessel = "paper";
  s.vessel_classes = {c};
  EXPECT_TRUE(Contains(Refusal(s), "Scenario.vessel_classes[0].ids[1] = 8"));
}

TEST(TrialChecksTest, ANullWorkspaceIsRefused) {
  EXPECT_THROW(FleetSimulation(Short(), TrialOptions{}, nullptr), std::invalid_argument);
}

}  // namespace
}  // namespace usvdmpc
