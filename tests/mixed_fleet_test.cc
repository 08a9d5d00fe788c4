// Mixed fleets (scenario `vessels`, experiments/README.md "Mixed fleets"):
// classes of vessels with their own hull preset, a perturbed hull, their own
// controller model and their own layer bounds.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {
namespace {

using nlohmann::json;

Scenario Load(const std::string& text) { return ScenarioFromJson(json::parse(text), "m.json"); }

// The JSON path of the error loading `text` gives ("" when it loads).
std::string ErrorPath(const std::string& text) {
  try {
    Load(text);
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "m.json");
    return e.json_path();
  }
  return "";
}

TrialResult RunDoc(const json& doc, TrialWorkspace* ws, bool trace = true) {
  TrialOptions options;
  options.record_trace = trace;
  return RunTrial(ScenarioFromJson(doc, "m.json"), options, ws);
}

std::vector<Eigen::Vector3d> Poses(const TrialResult& r, int i) { return r.vessels[i].pose; }

TEST(MixedFleetTest, IdsAreAListOrARangeAndEachVesselIsInOneClassAtMost) {
  const Scenario s = Load(R"({"vessels": [{"ids": [5, 2]}, {"ids": {"from": 3, "to": 4}},
                                          {"ids": {"from": 6}}]})");
  ASSERT_EQ(s.vessel_classes.size(), 3u);
  EXPECT_EQ(s.vessel_classes[0].ids, (std::vector<int>{2, 5}));
  EXPECT_EQ(s.vessel_classes[1].ids, (std::vector<int>{3, 4}));
  EXPECT_EQ(s.vessel_classes[2].ids, (std::vector<int>{6}));
  EXPECT_EQ(s.ClassOf(0), -1);  // the leader keeps the fleet-wide values
  EXPECT_EQ(s.ClassOf(1), 0);
  EXPECT_EQ(s.ClassOf(4), 0);
  EXPECT_EQ(s.ClassOf(5), 2);
  // A range over a generated fleet: every other follower of 7.
  const Scenario g = Load(R"({"formation": {"shape": "wedge", "n": 7},
                              "vessels": [{"ids": {"from": 2, "step": 2}}]})");
  EXPECT_EQ(g.vessel_classes[0].ids, (std::vector<int>{2, 4, 6}));

  EXPECT_EQ(ErrorPath(R"({"vessels": [{"vessel": "paper"}]})"), "vessels[0].ids");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [7]}]})"), "vessels[0].ids[0]");  // 6 vessels
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [0]}]})"), "vessels[0].ids[0]");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [2, 2]}]})"), "vessels[0].ids[1]");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": []}]})"), "vessels[0].ids");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": "all"}]})"), "vessels[0].ids");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": {"from": 4, "to": 3}}]})"), "vessels[0].ids.to");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": {"from": 2, "last": 3}}]})"), "vessels[0].ids.last");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [2, 3]}, {"ids": [4, 3]}]})"), "vessels[1].ids");
  EXPECT_EQ(ErrorPath(R"({"vessels": {"ids": [2]}})"), "vessels");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [2], "speed": 1}]})"), "vessels[0].speed");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [2], "vessel": "dinghy"}]})"), "vessels[0].vessel");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [2], "hull": {"mass": -1}}]})"),
            "vessels[0].hull.mass");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [2], "hull": {"drag": 0.1}}]})"),
            "vessels[0].hull.drag");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [2], "controller": {"damping": 11}}]})"),
            "vessels[0].controller.damping");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [2], "upper": {"input_min": [3, -2, -2]}}]})"),
            "vessels[0].upper.input_min[0]");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [2], "upper": {"Q": [1, 1, 1]}}]})"),
            "vessels[0].upper.Q");
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [2], "lower": {"input_max": [1]}}]})"),
            "vessels[0].lower.input_max");
}

TEST(MixedFleetTest, OneLengthUnitPerScenario) {
  // CyberShip II measures in metres, the paper's vessel in L: mixing them
  // needs the file to say which unit its numbers are in.
  EXPECT_EQ(ErrorPath(R"({"vessels": [{"ids": [1], "vessel": "cybership2"}]})"),
            "vessels[0].vessel");
  const Scenario s =
      Load(R"({"length_unit": "m", "vessels": [{"ids": [1], "vessel": "cybership2"}]})");
  EXPECT_EQ(s.length_unit, "m");
  EXPECT_EQ(s.vessel_classes[0].vessel, "cybership2");
}

TEST(MixedFleetTest, AClassInheritsWhatItOmits) {
  const Scenario s = Load(R"({
    "vessel": "cybership2", "reference": {"speed": 0.3}, "length_unit": "m",
    "upper": {"input_max": [0.5, 0, 0.2]}, "lower": {"input_max": [1.5, 1]},
    "controller": {"mass": 0.1},
    "vessels": [{"ids": [2]},
                {"ids": [3], "upper": {"input_min": [0, 0, -0.1]}, "controller": {"damping": 0.2}},
                {"ids": [4], "vessel": "paper", "hull": {"inertia": 0.3}},
                {"ids": [5], "controller": {"vessel": "paper", "mass": 0}}]})");
  const VesselClassConfig& same = s.vessel_classes[0];
  EXPECT_EQ(same.vessel, "cybership2");
  EXPECT_EQ(same.upper_input_min, s.upper.input_min);
  EXPECT_EQ(same.upper_input_max, s.upper.input_max);  // the file's, not the preset's
  EXPECT_EQ(same.lower_input_max, s.lower.input_max);
  EXPECT_EQ(same.controller.mass_error, 0.1);
  EXPECT_FALSE(same.controller.vessel.has_value());
  EXPECT_TRUE(same.hull.none());
  const VesselClassConfig& own = s.vessel_classes[1];
  EXPECT_EQ(own.upper_input_min, (std::array<double, 3>{0, 0, -0.1}));
  EXPECT_EQ(own.upper_input_max, s.upper.input_max);
  EXPECT_EQ(own.controller.mass_error, 0.1);
  EXPECT_EQ(own.controller.damping_error, 0.2);
  // Another preset brings its own bounds, not the fleet's.
  const VesselClassConfig& paper = s.vessel_classes[2];
  const VesselModel p = MakeVesselModel("paper");
  EXPECT_EQ(paper.upper_input_max, (std::array<double, 3>{p.velocity_max[0], p.velocity_max[1],
                                                          p.velocity_max[2]}));
  EXPECT_EQ(paper.lower_input_min, (std::array<double, 2>{p.tau_min[0], p.tau_min[1]}));
  EXPECT_EQ(paper.hull.inertia_error, 0.3);
  EXPECT_EQ(s.vessel_classes[3].controller.vessel, std::optional<std::string>("paper"));
  EXPECT_EQ(s.vessel_classes[3].controller.mass_error, 0.0);
  // The class's view of the scenario carries its values in the fleet-wide
  // fields and no classes.
  const Scenario view = s.ForClass(1);
  EXPECT_TRUE(view.vessel_classes.empty());
  EXPECT_EQ(view.upper.input_min, own.upper_input_min);
  EXPECT_EQ(view.controller.damping_error, 0.2);
  EXPECT_EQ(s.ForClass(2).vessel, "paper");
}

TEST(MixedFleetTest, ResolvedDocumentsRoundTripAndOmitTheKeyWithoutClasses) {
  EXPECT_FALSE(ScenarioToJson(Scenario{}).contains("vessels"));
  const Scenario s = Load(R"({"vessels": [{"ids": {"from": 4}, "hull": {"mass": 0.2},
                                           "lower": {"input_max": [0.5, 1]}}]})");
  const json doc = ScenarioToJson(s);
  ASSERT_TRUE(doc.contains("vessels"));
  EXPECT_EQ(doc["vessels"][0]["ids"], json::array({4, 5, 6}));
  EXPECT_EQ(ScenarioToJson(ScenarioFromJson(doc, "resolved.json")), doc);
}

// The resolved document of a run is the scenario it ran: read back, it runs
// the same trial, also when a class's controller model comes from a preset
// with another default tau_eq reading (paper: zero, CyberShip II: steady
// state), and when the fleet-wide controller's does.
TEST(MixedFleetTest, AResolvedDocumentRunsTheSameTrial) {
  json doc = ReadJsonFile(USVDMPC_SOURCE_DIR "/experiments/cybership2.json");
  doc["steps"] = 15;
  TrialWorkspace ws;
  json by_class = doc;
  by_class["vessels"] = json::parse(R"([{"ids": [6], "controller": {"vessel": "paper"}}])");
  json fleet_wide = doc;
  fleet_wide["controller"] = {{"vessel", "paper"}};
  for (const json& d : {by_class, fleet_wide}) {
    const Scenario s = ScenarioFromJson(d, "m.json");
    const json resolved = ScenarioToJson(s);
    const TrialResult first = RunDoc(d, &ws, false);
    const TrialResult again = RunDoc(resolved, &ws, false);
    EXPECT_EQ(first.formation_error, again.formation_error) << resolved.dump();
  }
  EXPECT_TRUE(ScenarioToJson(ScenarioFromJson(by_class, "m.json"))["lower"]["input_reference"]
                  .is_null());
  EXPECT_EQ(ScenarioToJson(ScenarioFromJson(fleet_wide, "m.json"))["lower"]["input_reference"],
            ToString(MakeVesselModel("paper").input_reference));
}

// The fleet-wide values are checked only where some vessel has them: a fleet
// whose every vessel predicts with the paper's model may use the reference
// lower solver at a period CyberShip II's model would refuse.
TEST(MixedFleetTest, OnlyTheModelsInUseAreCheckedAgainstTheReferenceSolver) {
  json doc = ReadJsonFile(USVDMPC_SOURCE_DIR "/experiments/cybership2.json");
  doc["lower"]["substeps"] = 1;
  doc["lower"]["solver"] = "reference";
  EXPECT_EQ(ErrorPath(doc.dump()), "lower.solver");
  doc["vessels"] = json::parse(R"([{"ids": {}, "controller": {"vessel": "paper"}}])");
  EXPECT_EQ(ErrorPath(doc.dump()), "");
  doc["vessels"][0]["ids"] = json::parse(R"({"from": 2})");
  EXPECT_EQ(ErrorPath(doc.dump()), "lower.solver");  // the leader keeps CyberShip II's
}

TEST(MixedFleetTest, SetReachesClassKeysAndBoundsStartFromTheClasssOwn) {
  json doc = json::object();
  SetScenarioPath(&doc, "vessels[0].ids", json::array({2, 3}), "--set");
  SetScenarioPath(&doc, "vessels[0].hull.mass", 0.25, "--set");
  EXPECT_EQ(Load(doc.dump()).vessel_classes[0].hull.mass_error, 0.25);
  // One element of an omitted bound: the rest is the class's bound.
  json c = json::parse(R"({"vessel": "cybership2", "upper": {"input_max": [0.5, 0, 0.2]},
                           "vessels": [{"ids": [2]}, {"ids": [3], "vessel": "cybership2"}]})");
  SetScenarioPath(&c, "vessels[0].upper.input_max[0]", 0.4, "--set");
  EXPECT_EQ(c["vessels"][0]["upper"]["input_max"], json::array({0.4, 0.0, 0.2}));
  json p = json::parse(R"({"length_unit": "m", "vessels": [{"ids": [1], "vessel": "cybership2"}]})");
  SetScenarioPath(&p, "vessels[0].lower.input_min[1]", -1.0, "--set");
  EXPECT_EQ(p["vessels"][0]["lower"]["input_min"], json::array({-2.0, -1.0}));
  EXPECT_THROW(SetScenarioPath(&doc, "vessels[0].speed", 1, "--set"), InputError);
  std::string why;
  EXPECT_TRUE(IsValidScenarioPath("vessels[3].controller.vessel", &why)) << why;
}

// A class that repeats the fleet-wide values changes no number: the
// per-class contexts, models and solvers are the fleet-wide ones.
TEST(MixedFleetTest, AClassOfTheFleetWideValuesChangesNothing) {
  for (const char* file : {"/experiments/paper_faults.json", "/experiments/cybership2.json"}) {
    json doc = ReadJsonFile(std::string(USVDMPC_SOURCE_DIR) + file);
    doc["steps"] = 40;
    TrialWorkspace ws;
    const TrialResult plain = RunDoc(doc, &ws);
    doc["vessels"] = json::parse(R"([{"ids": [2, 3]}, {"ids": {"from": 5}}])");
    const TrialResult classes = RunDoc(doc, &ws);
    EXPECT_EQ(plain.formation_error, classes.formation_error) << file;
    for (int i = 0; i < 6; ++i) EXPECT_EQ(Poses(plain, i), Poses(classes, i)) << file;
    EXPECT_EQ(plain.events.size(), classes.events.size()) << file;
  }
}

// Each hull moves by its own model: perturbing follower 4's hull moves
// follower 4 and leaves the leader (who listens to nobody) exactly where it
// was; perturbing the leader's hull moves the leader.
TEST(MixedFleetTest, EachHullMovesByItsOwnModel) {
  json doc = ReadJsonFile(USVDMPC_SOURCE_DIR "/experiments/cybership2.json");
  doc["steps"] = 30;
  TrialWorkspace ws;
  const TrialResult nominal = RunDoc(doc, &ws);
  doc["vessels"] = json::parse(R"([{"ids": [4], "hull": {"mass": 0.5, "damping": -0.3}}])");
  const TrialResult heavy4 = RunDoc(doc, &ws);
  EXPECT_EQ(Poses(nominal, 0), Poses(heavy4, 0));
  EXPECT_NE(Poses(nominal, 3), Poses(heavy4, 3));
  // The controllers predict with the nominal preset: the hull error is a
  // model error only vessel 4's own prediction meets.
  doc["vessels"][0]["ids"] = json::array({1});
  const TrialResult heavy1 = RunDoc(doc, &ws);
  EXPECT_NE(Poses(nominal, 0), Poses(heavy1, 0));
  // In the kinematic plant hulls do not move the vessels.
  doc["plant"] = "kinematic";
  const TrialResult k_heavy = RunDoc(doc, &ws);
  doc.erase("vessels");
  const TrialResult k_nominal = RunDoc(doc, &ws);
  EXPECT_EQ(k_nominal.formation_error, k_heavy.formation_error);
}

// A CyberShip II leader with paper-model followers: the leader listens to
// nobody, so it moves exactly as the leader of an all-CyberShip II fleet
// with the same bounds, while the followers differ from that fleet's.
TEST(MixedFleetTest, ACyberShipLeaderWithPaperFollowersLeadsAsInItsOwnFleet) {
  json doc = ReadJsonFile(USVDMPC_SOURCE_DIR "/experiments/cybership2.json");
  doc["steps"] = 30;
  TrialWorkspace ws;
  const TrialResult own = RunDoc(doc, &ws);
  json mixed = doc;
  mixed["vessel"] = "paper";
  mixed["length_unit"] = "m";
  mixed["vessels"] = {{{"ids", {1}},
                       {"vessel", "cybership2"},
                       {"upper", {{"input_min", doc["upper"]["input_min"]},
                                  {"input_max", doc["upper"]["input_max"]}}}}};
  // The followers' sway may be commanded: the paper's hull has a sway input.
  mixed["upper"]["input_min"] = json::array({0.0, -0.3, -0.2});
  mixed["upper"]["input_max"] = json::array({0.55, 0.3, 0.2});
  const TrialResult r = RunDoc(mixed, &ws);
  EXPECT_EQ(Poses(own, 0), Poses(r, 0));
  EXPECT_NE(Poses(own, 1), Poses(r, 1));
  EXPECT_EQ(r.upper.failures + r.lower.failures, 0);
  // The followers are commanded sway; the leader (a CyberShip II) never.
  double follower_sway = 0.0;
  for (int t = 0; t < r.steps_run; ++t) {
    EXPECT_EQ(r.vessels[0].upper_input[t].y(), 0.0);
    follower_sway = std::max(follower_sway, std::abs(r.vessels[1].upper_input[t].y()));
  }
  EXPECT_GT(follower_sway, 0.0);
}

TEST(MixedFleetTest, EachClassKeepsItsOwnBounds) {
  json doc = ReadJsonFile(USVDMPC_SOURCE_DIR "/experiments/paper.json");
  doc["steps"] = 20;
  doc["vessels"] = json::parse(R"([{"ids": [3], "upper": {"input_max": [0.6, 2, 2]}},
                                   {"ids": [2], "lower": {"input_min": [-0.05, -1],
                                                          "input_max": [0.05, 1]}}])");
  TrialWorkspace ws;
  const TrialResult r = RunDoc(doc, &ws);
  double surge_others = 0.0, thrust_others = 0.0, surge3 = 0.0, thrust2 = 0.0;
  for (int t = 0; t < r.steps_run; ++t) {
    surge3 = std::max(surge3, r.vessels[2].upper_input[t].x());
    thrust2 = std::max(thrust2, std::abs(r.vessels[1].lower_input[t].x()));
    for (int i : {0, 3, 4, 5}) {
      surge_others = std::max(surge_others, r.vessels[i].upper_input[t].x());
      thrust_others = std::max(thrust_others, std::abs(r.vessels[i].lower_input[t].x()));
    }
  }
  // The bounds bind: vessels 3 and 2 reach them, the others go beyond.
  EXPECT_DOUBLE_EQ(surge3, 0.6);
  EXPECT_DOUBLE_EQ(thrust2, 0.05);
  EXPECT_GT(surge_others, 0.6);
  EXPECT_GT(thrust_others, 0.05);
}

// The workspace keeps a solver per class: running a mixed fleet between two
// runs of a plain scenario changes nothing in the plain one.
TEST(MixedFleetTest, WorkspaceReuseAcrossClassesChangesNothing) {
  json doc = ReadJsonFile(USVDMPC_SOURCE_DIR "/experiments/cybership2.json");
  doc["steps"] = 15;
  json mixed = doc;
  mixed["vessels"] = json::parse(R"([{"ids": [2, 4], "hull": {"mass": 0.2},
                                      "controller": {"mass": 0.2},
                                      "lower": {"input_max": [1.0, 1.5]}},
                                     {"ids": [6], "upper": {"input_max": [0.4, 0, 0.2]}}])");
  TrialWorkspace fresh_plain, fresh_mixed, shared;
  const TrialResult plain = RunDoc(doc, &fresh_plain, false);
  const TrialResult mixed_alone = RunDoc(mixed, &fresh_mixed, false);
  EXPECT_EQ(RunDoc(doc, &shared, false).formation_error, plain.formation_error);
  EXPECT_EQ(RunDoc(mixed, &shared, false).formation_error, mixed_alone.formation_error);
  EXPECT_EQ(RunDoc(doc, &shared, false).formation_error, plain.formation_error);
  EXPECT_NE(plain.formation_error, mixed_alone.formation_error);
}

// experiments/mixed_fleet.json's claims (top-level README, "Operating
// conditions"): four kinds of CyberShip II hull under the two link faults
// keep the formation in band, both faults declared at onset, no false alarm.
TEST(MixedFleetTest, TheReadyMixedFleetKeepsItsFormationThroughTheFaults) {
  const json doc = ReadJsonFile(USVDMPC_SOURCE_DIR "/experiments/mixed_fleet.json");
  const Scenario s = ScenarioFromJson(doc, "mixed_fleet.json");
  ASSERT_EQ(s.vessel_classes.size(), 4u);
  TrialWorkspace ws;
  const TrialResult r = RunDoc(doc, &ws, false);
  const TrialMetrics& m = r.metrics;
  ASSERT_TRUE(m.converged_step.has_value());
  EXPECT_LE(*m.converged_step, s.success.settle_within);
  EXPECT_EQ(m.false_alarms, 0);
  ASSERT_EQ(m.faults.size(), 2u);
  for (const FaultMetrics& f : m.faults) {
    EXPECT_TRUE(f.detected);
    EXPECT_EQ(f.detection_delay, 0);
  }
  EXPECT_TRUE(m.success);
  // The perturbed hulls matter: the same file without its classes is
  // another trial.
  json plain = doc;
  plain.erase("vessels");
  EXPECT_NE(RunDoc(plain, &ws, false).formation_error, r.formation_error);
}

}  // namespace
}  // namespace usvdmpc
