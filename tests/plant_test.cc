// The fleet's truth (sim/plant.h, SPEC §4-§6.3): the kinematic plant moves a
// hull by the upper layer's own map, the dynamic plant integrates the hull in
// the water, the current carries a hull along, and an actuator fault scales
// what reaches the water.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/model/kinematics.h"
#include "usvdmpc/model/vessel.h"
#include "usvdmpc/sim/plant.h"

namespace usvdmpc {
namespace {

using nlohmann::json;

// The paper's scenario with `changes` on top.
Scenario Paper(json changes = json::object()) {
  changes["steps"] = 10;
  return ScenarioFromJson(changes, "test");
}

// One hull model per vessel, all the scenario's preset.
struct Hulls {
  explicit Hulls(const Scenario& s) : model(MakeVesselModel(s.vessel)) {
    for (int i = 0; i < s.num_vessels(); ++i) pointers.push_back(&model);
  }
  VesselModel model;
  std::vector<const VesselModel*> pointers;
};

TEST(PlantTest, AKinematicStepIsTheUpperLayersMap) {
  const Scenario s = Paper({{"plant", "kinematic"}});
  const Hulls hulls(s);
  Plant plant(s, hulls.pointers, 1, 0);
  const Eigen::Vector3d before = plant.state(2).pose;
  const Eigen::Vector3d command(0.8, -0.1, 0.05);
  plant.ApplyCommand(2, command);
  const Eigen::Vector3d expected =
      KinematicStep(before, command, before.z(), s.dt, Eigen::Vector2d::Zero());
  EXPECT_EQ(plant.state(2).pose, expected);
  EXPECT_EQ(plant.state(2).nu, command);
  // The step moved the hull: the test would see a plant that ignores the command.
  EXPECT_GT((plant.state(2).pose - before).head<2>().norm(), 1.0);
}

TEST(PlantTest, InStillWaterWithoutThrustTheDynamicHullSlowsDown) {
  // CyberShip II: a damped hull (the paper's vessel has no damping at all).
  const Scenario s = Paper({{"plant", "dynamic"}, {"vessel", "cybership2"}});
  const Hulls hulls(s);
  Plant plant(s, hulls.pointers, 1, 0);
  const Eigen::Vector3d nu0 = plant.state(0).nu;
  ASSERT_GT(nu0.x(), 0.0);  // the paper's fleet starts at the reference speed
  double previous = nu0.x();
  for (int k = 0; k < 5; ++k) {
    plant.ApplyThrust(0, Eigen::Vector2d::Zero(), s.dt);
    const double surge = plant.state(0).nu.x();
    EXPECT_LT(surge, previous) << k;  // damping only: it decays...
    EXPECT_GT(surge, 0.0) << k;       // ...without reversing
    previous = surge;
  }
  EXPECT_TRUE(plant.state(0).nu.allFinite());
}

TEST(PlantTest, ACurrentCarriesAStoppedHullAtItsSpeed) {
  const double speed = 0.3, direction = 0.5;
  const Eigen::Vector2d drift = speed * Eigen::Vector2d(std::cos(direction), std::sin(direction));
  const json current = {{"current", {{"speed", speed}, {"direction", direction}}}};

  // Dynamic: a hull at rest in the water moves with it, and stays at rest
  // relative to it.
  json velocities = json::array();
  for (int i = 0; i < Paper().num_vessels(); ++i) velocities.push_back({0.0, 0.0, 0.0});
  const Scenario dynamic = Paper({{"plant", "dynamic"},
                                  {"disturbance", current},
                                  {"initial", {{"velocities", velocities}}}});
  const Hulls hulls(dynamic);
  Plant plant(dynamic, hulls.pointers, 1, 0);
  EXPECT_NEAR((plant.current(1) - drift).norm(), 0.0, 1e-15);
  const Eigen::Vector3d before = plant.state(1).pose;
  plant.ApplyThrust(1, Eigen::Vector2d::Zero(), dynamic.dt);
  const Eigen::Vector3d after = plant.state(1).pose;
  EXPECT_NEAR((after.head<2>() - before.head<2>() - dynamic.dt * drift).norm(), 0.0, 1e-12);
  EXPECT_NEAR(after.z(), before.z(), 1e-12);
  EXPECT_NEAR(plant.state(1).nu.norm(), 0.0, 1e-12);

  // Kinematic: a zero command moves the hull by T c (SPEC §4).
  const Scenario kinematic = Paper({{"plant", "kinematic"}, {"disturbance", current}});
  const Hulls kinematic_hulls(kinematic);
  Plant ideal(kinematic, kinematic_hulls.pointers, 1, 0);
  const Eigen::Vector3d start = ideal.state(1).pose;
  ideal.ApplyCommand(1, Eigen::Vector3d::Zero());
  EXPECT_NEAR((ideal.state(1).pose.head<2>() - start.head<2>() - kinematic.dt * drift).norm(),
              0.0, 1e-12);
}

TEST(PlantTest, AnActuatorFaultScalesItsVesselsInputInsideItsWindowOnly) {
  // faults[].agent is the 1-based id: vessel 3 is index 2.
  const Scenario s = Paper({{"faults",
                             {{{"type", "actuator"}, {"agent", 3}, {"start", 4}, {"end", 7},
                               {"magnitude", 0.4}},
                              {{"type", "actuator"}, {"agent", 3}, {"start", 6}, {"end", 8},
                               {"magnitude", 0.5}}}}});
  const Hulls hulls(s);
  const Plant plant(s, hulls.pointers, 1, 0);
  EXPECT_DOUBLE_EQ(plant.ActuatorScale(2, 3), 1.0);
  EXPECT_DOUBLE_EQ(plant.ActuatorScale(2, 4), 0.6);
  EXPECT_DOUBLE_EQ(plant.ActuatorScale(2, 6), 0.6 * 0.5);  // both: they multiply
  EXPECT_DOUBLE_EQ(plant.ActuatorScale(2, 7), 0.5);
  EXPECT_DOUBLE_EQ(plant.ActuatorScale(2, 8), 1.0);
  for (int i : {0, 1, 3}) EXPECT_DOUBLE_EQ(plant.ActuatorScale(i, 6), 1.0) << i;
}

}  // namespace
}  // namespace usvdmpc
