#include "usvdmpc/io/scenario_io.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace usvdmpc {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

::testing::AssertionResult HasSubstr(const std::string& text, const std::string& part) {
  if (text.find(part) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "\"" << text << "\" does not contain \"" << part << "\"";
}

// Runs ScenarioFromJson and returns the InputError it must throw.
InputError ExpectInputError(const json& doc) {
  try {
    ScenarioFromJson(doc, "test.json");
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError for " << doc.dump();
  return InputError("", "", "");
}

// The defaults document with `path` set to `value`.
json DefaultsWith(const std::string& path, const json& value) {
  json doc = ScenarioDefaults();
  SetScenarioPath(&doc, path, value, "test");
  return doc;
}

// A scratch directory per test, removed afterwards.
class TempDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::path(::testing::TempDir()) /
           ("usvdmpc_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string WriteFile(const std::string& name, const std::string& text) const {
    const fs::path path = dir_ / name;
    std::ofstream(path) << text;
    return path.string();
  }

  fs::path dir_;
};

TEST(InputErrorTest, WhatNamesFilePathAndMessage) {
  EXPECT_STREQ(InputError("a.json", "pv.sigma", "must be > 0").what(),
               "a.json: pv.sigma: must be > 0");
  EXPECT_STREQ(InputError("a.json", "", "cannot open file").what(), "a.json: cannot open file");
}

TEST(ScenarioDefaultsTest, HasEveryKeyOfTheSpec) {
  const json& d = ScenarioDefaults();
  for (const char* key : {"name", "steps", "dt", "plant", "vessel", "length_unit", "integrator_dt",
                          "algorithm", "horizon", "upper", "lower", "reference", "formation",
                          "initial", "topology", "pv", "disturbance", "sensing", "network",
                          "faults", "controller", "vessels", "success"}) {
    EXPECT_TRUE(d.contains(key)) << key;
  }
  EXPECT_EQ(d.size(), 23u);
  EXPECT_EQ(d["vessels"], json::array());  // no mixed-fleet class
  // The vessel preset's, and the generators unset.
  EXPECT_TRUE(d["length_unit"].is_null());
  EXPECT_TRUE(d["lower"]["input_reference"].is_null());
  EXPECT_TRUE(d["formation"]["shape"].is_null());
  EXPECT_TRUE(d["topology"]["generate"]["senders"].is_null());
  EXPECT_TRUE(d["initial"]["near_slots"]["spread"].is_null());
  EXPECT_TRUE(d["integrator_dt"].is_null());
  EXPECT_TRUE(d["lower"]["np"].is_null());
  EXPECT_TRUE(d["lower"]["nc"].is_null());
  EXPECT_EQ(d["steps"], 50);
  EXPECT_EQ(d["dt"], 2.0);
  EXPECT_EQ(d["upper"]["terminal"], json::array({100, 100, 100}));
  EXPECT_EQ(d["lower"]["R"], json::array({1, 1}));
  EXPECT_EQ(d["topology"]["edges"], json::parse("[[1,2],[1,3],[2,4],[2,5],[3,5],[3,6]]"));
  EXPECT_EQ(d["topology"]["backups"], json::parse(R"({"4": [5], "6": [5]})"));
  EXPECT_EQ(d["initial"]["velocities"], "uniform");
  EXPECT_EQ(d["initial"]["poses"][3], json::array({2, 10, 1}));
  EXPECT_EQ(d["formation"]["offsets"][4], json::array({-2, 0}));
  EXPECT_EQ(d["pv"]["sigma"], 0.5);
  EXPECT_EQ(d["disturbance"]["gust"]["tau"], 10.0);
  EXPECT_EQ(d["faults"], json::array());
  EXPECT_EQ(d["success"]["diverged"], 100.0);
  EXPECT_EQ(d["success"]["safety_distance"], 0.0);
  EXPECT_EQ(d["success"]["fail_on_collision"], false);
  EXPECT_EQ(d["sensing"]["pose_std"], json::array({0, 0, 0}));
  EXPECT_EQ(d["sensing"]["velocity_bias"], json::array({0, 0, 0}));
  EXPECT_EQ(d["network"]["loss"], 0.0);
  EXPECT_EQ(d["network"]["links"], json::array());
}

TEST(ScenarioFromJsonTest, EmptyDocumentIsThePaperScenario) {
  const Scenario s = ScenarioFromJson(json::object(), "test.json");
  EXPECT_EQ(s.name, "paper");
  EXPECT_EQ(s.num_vessels(), 6);
  EXPECT_DOUBLE_EQ(s.integrator_step(), 0.1);
  EXPECT_EQ(s.lower_np(), 5);
  EXPECT_EQ(s.lower_nc(), 4);
  EXPECT_EQ(s.topology.backups.at(6), std::vector<int>{5});
  EXPECT_TRUE(s.initial_velocities.empty());
  EXPECT_EQ(ScenarioToJson(s), ScenarioToJson(Scenario{}));
}

TEST(ScenarioFromJsonTest, DefaultsRoundTrip) {
  const Scenario s = ScenarioFromJson(ScenarioDefaults(), "defaults");
  const json resolved = ScenarioToJson(s);
  EXPECT_EQ(resolved["integrator_dt"], 0.1);
  EXPECT_EQ(resolved["lower"]["np"], 5);
  EXPECT_EQ(resolved["lower"]["nc"], 4);
  const Scenario again = ScenarioFromJson(resolved, "resolved");
  EXPECT_EQ(ScenarioToJson(again), resolved);
  // Every key of the defaults is present in the resolved form, and vice
  // versa, but the generators' keys: a resolved document lists the offsets,
  // edges and poses they make, and the network's latency, burst and
  // out_of_order, written only when set (so that documents without them
  // read as before), and likewise `vessels`, the classes of a mixed fleet.
  EXPECT_EQ(resolved.size() + 1, ScenarioDefaults().size());
  EXPECT_FALSE(resolved.contains("vessels"));
  const std::map<std::string, size_t> generators = {
      {"formation", 3}, {"initial", 1}, {"topology", 1}, {"network", 3}};
  for (const auto& item : ScenarioDefaults().items()) {
    if (item.key() == "vessels") continue;
    ASSERT_TRUE(resolved.contains(item.key())) << item.key();
    if (item.value().is_object()) {
      const size_t extra = generators.count(item.key()) ? generators.at(item.key()) : 0;
      EXPECT_EQ(resolved[item.key()].size() + extra, item.value().size()) << item.key();
    }
  }
}

TEST(ScenarioFromJsonTest, NonDefaultScenarioRoundTrips) {
  const json doc = json::parse(R"({
    "name": "custom", "steps": 80, "dt": 0.5, "plant": "dynamic", "vessel": "cybership2",
    "integrator_dt": 0.05, "algorithm": "dmpc_no_pv",
    "horizon": {"np": 8, "nc": 3},
    "upper": {"Q": [2, 2, 0], "kinematics": "frozen_heading", "input_min": [-1, -1, -1]},
    "lower": {"R": [0.5, 0.5], "substeps": 2, "reference": "plan", "np": 6},
    "reference": {"start": [0, 0], "heading": 0.3, "speed": 0.5},
    "formation": {"offsets": [[0, 0], [-1, 1], [-1, -1]]},
    "initial": {"poses": [[0, 0, 0], [-1, 1, 0], [-1, -1, 0]],
                "velocities": [[0.5, 0, 0], [0.4, 0, 0], [0.6, 0, 0.1]]},
    "topology": {"edges": [[1, 2], [1, 3], [2, 3]], "backups": {"3": [2]}},
    "pv": {"sigma": 0.2, "gain": 0.5, "residual": "y", "drop_timeout": 3},
    "disturbance": {"current": {"speed": 0.1, "direction": 1.5}, "force": {"sway": 0.2},
                    "gust": {"std": 0.05, "tau": 4}},
    "faults": [{"type": "ramp", "link": [1, 2], "start": 5, "end": 9, "magnitude": 0.1,
                "direction": 1.57},
               {"type": "actuator", "agent": 3, "start": 0, "end": 80, "magnitude": 0.5}],
    "success": {"tolerance": 0.2, "hold": 5, "settle_within": 30, "recover_within": 15,
                "diverged": 50, "safety_distance": 0.4, "fail_on_collision": true},
    "sensing": {"pose_std": [0.1, 0.1, 0.01], "pose_bias": [0, -0.2, 0],
                "velocity_std": [0.05, 0, 0], "velocity_bias": [0.01, 0, 0]},
    "network": {"loss": 0.1, "links": [{"link": [1, 2], "loss": 0.5}]}
  })");
  // Edge 2->3 is active, so a backup 2->3 would be a duplicate; drop it.
  json fixed = doc;
  fixed["topology"]["backups"] = json::object();
  const Scenario s = ScenarioFromJson(fixed, "custom.json");
  EXPECT_EQ(s.plant, PlantMode::kDynamic);
  EXPECT_EQ(s.algorithm, Algorithm::kDmpcNoPv);
  EXPECT_EQ(s.upper.kinematics, UpperKinematics::kFrozenHeading);
  EXPECT_EQ(s.upper.Q, (std::array<double, 3>{2, 2, 0}));
  EXPECT_EQ(s.lower_np(), 6);
  EXPECT_EQ(s.lower_nc(), 3);
  EXPECT_EQ(s.initial_velocities.size(), 3u);
  EXPECT_EQ(s.faults.size(), 2u);
  EXPECT_EQ(s.faults[0].type, FaultType::kRamp);
  EXPECT_EQ(s.faults[0].link, (std::array<int, 2>{1, 2}));
  EXPECT_EQ(s.faults[1].agent, 3);
  EXPECT_DOUBLE_EQ(s.disturbance.force.sway, 0.2);
  EXPECT_DOUBLE_EQ(s.success.safety_distance, 0.4);
  EXPECT_TRUE(s.success.fail_on_collision);
  EXPECT_EQ(s.sensing.pose_bias, (std::array<double, 3>{0, -0.2, 0}));
  EXPECT_EQ(s.sensing.velocity_std, (std::array<double, 3>{0.05, 0, 0}));
  EXPECT_DOUBLE_EQ(s.network.LossOn(1, 2), 0.5);
  EXPECT_DOUBLE_EQ(s.network.LossOn(1, 3), 0.1);
  const json resolved = ScenarioToJson(s);
  EXPECT_FALSE(resolved["faults"][0].contains("agent"));
  EXPECT_FALSE(resolved["faults"][1].contains("link"));
  EXPECT_EQ(resolved["faults"][1]["direction"], 0.0);
  EXPECT_EQ(ScenarioToJson(ScenarioFromJson(resolved, "resolved")), resolved);

  // The original, with its duplicate backup, is refused.
  EXPECT_EQ(ExpectInputError(doc).json_path(), "topology.backups.3[0]");
}

TEST(ScenarioFromJsonTest, IntegralFloatsAreIntegers) {
  EXPECT_EQ(ScenarioFromJson(json{{"steps", 10.0}}, "t").steps, 10);
  EXPECT_EQ(ExpectInputError(json{{"steps", 10.5}}).json_path(), "steps");
}

TEST(ScenarioFromJsonTest, TopLevelMustBeAnObject) {
  const InputError e = ExpectInputError(json::array());
  EXPECT_EQ(e.json_path(), "");
  EXPECT_EQ(e.file(), "test.json");
}

TEST(ScenarioFromJsonTest, WrongTypeNamesTheKeyAndTheExpectedType) {
  const InputError e = ExpectInputError(json{{"steps", "ten"}});
  EXPECT_EQ(e.json_path(), "steps");
  EXPECT_TRUE(HasSubstr(e.message(), "integer"));
  EXPECT_TRUE(HasSubstr(e.what(), "test.json: steps: "));

  EXPECT_EQ(ExpectInputError(json{{"dt", true}}).json_path(), "dt");
  EXPECT_EQ(ExpectInputError(json{{"upper", 1}}).json_path(), "upper");
  EXPECT_EQ(ExpectInputError(DefaultsWith("upper.Q[1]", "x")).json_path(), "upper.Q[1]");
  EXPECT_EQ(ExpectInputError(DefaultsWith("initial.poses[2]", json::array({1, 2}))).json_path(),
            "initial.poses[2]");
}

TEST(ScenarioFromJsonTest, NegativeSigmaIsRejected) {
  const InputError e = ExpectInputError(DefaultsWith("pv.sigma", -0.5));
  EXPECT_EQ(e.json_path(), "pv.sigma");
  EXPECT_TRUE(HasSubstr(e.message(), "> 0"));
  EXPECT_EQ(ExpectInputError(DefaultsWith("pv.sigma", 0)).json_path(), "pv.sigma");
}

TEST(ScenarioFromJsonTest, UnknownKeysAreRejectedWithTheirPath) {
  EXPECT_EQ(ExpectInputError(json{{"pv", {{"sigmaa", 0.5}}}}).json_path(), "pv.sigmaa");
  const InputError top = ExpectInputError(json{{"foo", 1}});
  EXPECT_EQ(top.json_path(), "foo");
  EXPECT_EQ(top.message(), "unknown key");
  EXPECT_EQ(ExpectInputError(json{{"disturbance", {{"gust", {{"sd", 1}}}}}}).json_path(),
            "disturbance.gust.sd");
  json fault_doc = DefaultsWith("faults[0]", json::parse(R"({"type": "bias", "link": [2, 4],
      "start": 1, "end": 2, "magnitude": 1, "colour": "red"})"));
  EXPECT_EQ(ExpectInputError(fault_doc).json_path(), "faults[0].colour");
}

TEST(ScenarioFromJsonTest, RangeChecksNameTheirPath) {
  const std::vector<std::pair<std::string, json>> cases = {
      {"steps", 0},
      {"steps", 100001},
      {"dt", 0.0},
      {"plant", "hydrofoil"},
      {"vessel", "titanic"},
      {"algorithm", "dmpc"},
      {"horizon.np", 51},
      {"horizon.nc", 6},
      {"upper.R", json::array({1, 1})},
      {"upper.F[2]", -1},
      {"upper.input_min[0]", 3},
      {"upper.kinematics", "linear"},
      {"lower.substeps", 0},
      {"lower.reference", "last"},
      {"lower.np", 0},
      {"lower.nc", 6},
      {"reference.start", json::array({1, 2, 3})},
      {"reference.speed", -1},
      {"formation.offsets", json::array()},
      {"initial.velocities", "still"},
      {"pv.gain", -1},
      {"pv.residual", "x"},
      {"pv.detector", "chi2"},
      {"pv.drop_timeout", 0},
      {"pv.cusum.drift", -0.1},
      {"pv.cusum.threshold", 0},
      {"pv.window.length", 0},
      {"pv.window.length", 1001},
      {"pv.window.threshold", -1},
      {"disturbance.current.speed", -0.1},
      {"disturbance.gust.std", -1},
      {"disturbance.gust.tau", 0},
      {"success.tolerance", 0},
      {"success.hold", 0},
      {"success.settle_within", -1},
      {"success.recover_within", -1},
      {"success.diverged", 0.05},
      {"success.safety_distance", -0.1},
      {"success.fail_on_collision", 1},
      {"success.fail_on_collision", "yes"},
      {"sensing.pose_std[1]", -0.1},
      {"sensing.pose_std", json::array({0.1, 0.1})},
      {"sensing.pose_bias[2]", "x"},
      {"sensing.velocity_std[0]", -1},
      {"sensing.velocity_bias", 0.1},
      {"network.loss", 1.5},
      {"network.loss", -0.1},
      {"network.links", json::object()},
  };
  for (const auto& [path, value] : cases) {
    const InputError e = ExpectInputError(DefaultsWith(path, value));
    EXPECT_EQ(e.json_path(), path) << value.dump() << ": " << e.what();
  }
  json too_fine = DefaultsWith("lower.substeps", 8);
  too_fine["integrator_dt"] = 0.5;  // dt / substeps = 0.25
  EXPECT_EQ(ExpectInputError(too_fine).json_path(), "integrator_dt");
  EXPECT_EQ(ScenarioFromJson(DefaultsWith("integrator_dt", 0.25), "t").integrator_step(), 0.25);
}

TEST(ScenarioFromJsonTest, InheritedHorizonsMustFit) {
  // nc defaults to 4, which does not fit np = 3.
  EXPECT_EQ(ExpectInputError(json{{"horizon", {{"np", 3}}}}).json_path(), "horizon.nc");
  EXPECT_EQ(ScenarioFromJson(json{{"horizon", {{"np", 3}, {"nc", 3}}}}, "t").lower_nc(), 3);
  // lower.nc inherits 4 from horizon.nc, which does not fit lower.np = 2.
  EXPECT_EQ(ExpectInputError(json{{"lower", {{"np", 2}}}}).json_path(), "lower.np");
}

TEST(ScenarioFromJsonTest, ManySubstepsShortenTheDefaultIntegratorStep) {
  const Scenario s = ScenarioFromJson(json{{"lower", {{"substeps", 40}}}}, "t");
  EXPECT_DOUBLE_EQ(s.integrator_step(), 2.0 / 40);
  EXPECT_EQ(ScenarioToJson(ScenarioFromJson(ScenarioToJson(s), "t")), ScenarioToJson(s));
}

TEST(ScenarioFromJsonTest, NonFiniteNumbersAreRejected) {
  EXPECT_EQ(
      ExpectInputError(DefaultsWith("reference.heading", std::numeric_limits<double>::infinity()))
          .json_path(),
      "reference.heading");
}

TEST(ScenarioFromJsonTest, PosesMustMatchTheFormation) {
  const InputError e = ExpectInputError(
      json{{"formation", {{"offsets", json::parse("[[0,0],[-1,1],[-1,-1]]")}}},
           {"topology", {{"edges", json::parse("[[1,2],[1,3]]")}, {"backups", json::object()}}}});
  EXPECT_EQ(e.json_path(), "initial.poses");
  EXPECT_TRUE(HasSubstr(e.message(), "3 vessels"));
  json velocities = ScenarioDefaults();
  velocities["initial"]["velocities"] = json::parse("[[1,0,0],[1,0,0]]");
  EXPECT_EQ(ExpectInputError(velocities).json_path(), "initial.velocities");
}

TEST(ScenarioFromJsonTest, TopologyIdsAreChecked) {
  EXPECT_EQ(ExpectInputError(DefaultsWith("topology.edges[6]", json::array({2, 7}))).json_path(),
            "topology.edges[6][1]");
  EXPECT_EQ(ExpectInputError(DefaultsWith("topology.edges[6]", json::array({4, 4}))).json_path(),
            "topology.edges[6]");
  EXPECT_EQ(ExpectInputError(DefaultsWith("topology.edges[6]", json::array({1, 2}))).json_path(),
            "topology.edges[6]");
  EXPECT_EQ(ExpectInputError(DefaultsWith("topology.backups.7", json::array({1}))).json_path(),
            "topology.backups.7");
  EXPECT_EQ(ExpectInputError(DefaultsWith("topology.backups.1", json::array({2}))).json_path(),
            "topology.backups.1");
  EXPECT_EQ(ExpectInputError(DefaultsWith("topology.backups.4", json::array({4}))).json_path(),
            "topology.backups.4[0]");
  // 2->4 is already active.
  EXPECT_EQ(ExpectInputError(DefaultsWith("topology.backups.4", json::array({5, 2}))).json_path(),
            "topology.backups.4[1]");
  json leading_zero = ScenarioDefaults();
  leading_zero["topology"]["backups"] = json::parse(R"({"04": [5]})");
  EXPECT_EQ(ExpectInputError(leading_zero).json_path(), "topology.backups.04");
}

TEST(ScenarioFromJsonTest, TopologyLeavingAVesselCutOffIsRejected) {
  // Without 3->6 and without a backup for 6, vessel 6 hears nobody.
  json doc = ScenarioDefaults();
  doc["topology"]["edges"] = json::parse("[[1,2],[1,3],[2,4],[2,5],[3,5]]");
  doc["topology"]["backups"] = json::parse(R"({"4": [5]})");
  const InputError e = ExpectInputError(doc);
  EXPECT_EQ(e.json_path(), "topology");
  EXPECT_TRUE(HasSubstr(e.message(), "vessel 6"));
}

TEST(ScenarioFromJsonTest, BackupThatCutsAVesselOffIsRejected) {
  // With 6->3 applied, 3 hears only 6, which hears only 3.
  const InputError e = ExpectInputError(DefaultsWith("topology.backups.3", json::array({6})));
  EXPECT_EQ(e.json_path(), "topology");
  EXPECT_TRUE(HasSubstr(e.message(), "vessel 3"));
  EXPECT_TRUE(HasSubstr(e.message(), "6->3"));
}

json BiasFault(const json& link) {
  return json{{"type", "bias"}, {"link", link},     {"start", 17},
              {"end", 30},      {"magnitude", 1.0}, {"direction", 1.5707963267948966}};
}

TEST(ScenarioFromJsonTest, LossOnAMissingOrRepeatedLinkIsRejected) {
  const json on_2_6 = json::array({json{{"link", json::array({2, 6})}, {"loss", 0.5}}});
  const InputError e = ExpectInputError(DefaultsWith("network.links", on_2_6));
  EXPECT_EQ(e.json_path(), "network.links[0].link");
  EXPECT_TRUE(HasSubstr(e.message(), "2->6"));
  const json twice = json::array({json{{"link", json::array({2, 4})}, {"loss", 0.5}},
                                  json{{"link", json::array({2, 4})}, {"loss", 0.1}}});
  const InputError e2 = ExpectInputError(DefaultsWith("network.links", twice));
  EXPECT_EQ(e2.json_path(), "network.links[1].link");
  EXPECT_TRUE(HasSubstr(e2.message(), "twice"));
  const json unknown = json::array({json{{"link", json::array({2, 4})}, {"rate", 0.5}}});
  EXPECT_EQ(ExpectInputError(DefaultsWith("network.links", unknown)).json_path(),
            "network.links[0].rate");
  EXPECT_EQ(ExpectInputError(DefaultsWith("network.links[0].loss", 0.5)).json_path(),
            "network.links[0].link");
  EXPECT_EQ(ExpectInputError(DefaultsWith("network.links[0]", json{{"link", json::array({1, 2})}}))
                .json_path(),
            "network.links[0].loss");
  EXPECT_EQ(ExpectInputError(DefaultsWith("network.links[0]",
                                          json{{"link", json::array({1, 2})}, {"loss", 2}}))
                .json_path(),
            "network.links[0].loss");
  // A backup link may lose messages too.
  const json backup = json::array({json{{"link", json::array({5, 4})}, {"loss", 1}}});
  EXPECT_DOUBLE_EQ(ScenarioFromJson(DefaultsWith("network.links", backup), "t").network.LossOn(5, 4),
                   1.0);
}

TEST(ScenarioFromJsonTest, FaultOnAMissingLinkIsRejected) {
  const InputError e = ExpectInputError(DefaultsWith("faults[0]", BiasFault({2, 6})));
  EXPECT_EQ(e.json_path(), "faults[0].link");
  EXPECT_TRUE(HasSubstr(e.message(), "2->6"));
  EXPECT_EQ(ExpectInputError(DefaultsWith("faults[0]", BiasFault({2, 9}))).json_path(),
            "faults[0].link");
  // A backup link is a valid target, and so is the paper's 2->4.
  EXPECT_EQ(ScenarioFromJson(DefaultsWith("faults[0]", BiasFault({5, 4})), "t").faults.size(), 1u);
  const Scenario s = ScenarioFromJson(DefaultsWith("faults[0]", BiasFault({2, 4})), "t");
  EXPECT_EQ(s.faults[0].link, (std::array<int, 2>{2, 4}));
  EXPECT_EQ(s.faults[0].start, 17);
  EXPECT_EQ(s.faults[0].end, 30);
}

TEST(ScenarioFromJsonTest, FaultFieldsAreChecked) {
  const auto fault_error = [](const std::string& edit, const json& value) {
    json fault = BiasFault({2, 4});
    if (value.is_null()) {
      fault.erase(edit);
    } else {
      fault[edit] = value;
    }
    return ExpectInputError(DefaultsWith("faults[0]", fault)).json_path();
  };
  EXPECT_EQ(fault_error("type", nullptr), "faults[0].type");
  EXPECT_EQ(fault_error("type", "jam"), "faults[0].type");
  EXPECT_EQ(fault_error("link", nullptr), "faults[0].link");
  EXPECT_EQ(fault_error("agent", 2), "faults[0].agent");
  EXPECT_EQ(fault_error("start", nullptr), "faults[0].start");
  EXPECT_EQ(fault_error("start", -1), "faults[0].start");
  EXPECT_EQ(fault_error("end", 17), "faults[0].end");
  EXPECT_EQ(fault_error("end", nullptr), "faults[0].end");
  EXPECT_EQ(fault_error("magnitude", nullptr), "faults[0].magnitude");
  EXPECT_EQ(fault_error("magnitude", -1), "faults[0].magnitude");
  EXPECT_EQ(fault_error("direction", "left"), "faults[0].direction");
  EXPECT_EQ(fault_error("link", json::array({2, "4"})), "faults[0].link[1]");

  const json actuator =
      json{{"type", "actuator"}, {"agent", 3}, {"start", 0}, {"end", 5}, {"magnitude", 0.5}};
  EXPECT_EQ(ScenarioFromJson(DefaultsWith("faults[0]", actuator), "t").faults[0].agent, 3);
  json too_strong = actuator;
  too_strong["magnitude"] = 1.5;
  EXPECT_EQ(ExpectInputError(DefaultsWith("faults[0]", too_strong)).json_path(),
            "faults[0].magnitude");
  json with_link = actuator;
  with_link["link"] = json::array({2, 4});
  EXPECT_EQ(ExpectInputError(DefaultsWith("faults[0]", with_link)).json_path(), "faults[0].link");
  json no_agent = actuator;
  no_agent.erase("agent");
  no_agent["type"] = "compromised";
  EXPECT_EQ(ExpectInputError(DefaultsWith("faults[0]", no_agent)).json_path(), "faults[0].agent");
  json bad_agent = actuator;
  bad_agent["agent"] = 7;
  EXPECT_EQ(ExpectInputError(DefaultsWith("faults[0]", bad_agent)).json_path(), "faults[0].agent");
  // The second fault's index is in the path.
  json two = DefaultsWith("faults[0]", actuator);
  SetScenarioPath(&two, "faults[1]", BiasFault({3, 4}), "test");
  EXPECT_EQ(ExpectInputError(two).json_path(), "faults[1].link");
}

TEST(ScenarioPathTest, ValidPaths) {
  std::string why;
  for (const char* path :
       {"pv.sigma", "horizon.np", "faults[0].start", "faults[12].link[1]", "faults[3]", "faults",
        "initial.poses[2][1]", "initial.velocities[1][0]", "formation.offsets[1]", "upper.Q[0]",
        "topology.backups.4", "topology.backups.5[0]", "topology.edges[7]", "disturbance.gust.std",
        "integrator_dt", "lower.np", "upper", "success.safety_distance",
        "success.fail_on_collision", "sensing.pose_std[2]", "sensing.velocity_bias", "network.loss",
        "network.links[0].loss", "network.links[1].link[0]"}) {
    EXPECT_TRUE(IsValidScenarioPath(path, &why)) << path << ": " << why;
  }
}

TEST(ScenarioPathTest, InvalidPaths) {
  for (const char* path : {"",
                           "pv.sigmaa",
                           "foo",
                           "pv..sigma",
                           ".pv",
                           "pv.",
                           "upper.Q[3]",
                           "upper.Q[-1]",
                           "upper.Q[x]",
                           "upper.Q.first",
                           "pv[0]",
                           "pv.sigma.x",
                           "faults.start",
                           "faults[0].colour",
                           "topology.backups.x",
                           "topology.backups.04",
                           "initial.poses[0][3]",
                           "faults[0]start",
                           "steps[0]",
                           "upper.Q[0",
                           "[0]"}) {
    std::string why;
    EXPECT_FALSE(IsValidScenarioPath(path, &why)) << path;
    EXPECT_FALSE(why.empty()) << path;
  }
}

// topology.backups is keyed by receiver id, up to the fleet's cap of
// model/limits.h and not beyond.
TEST(ScenarioPathTest, ReceiverKeysReachTheFleetCap) {
  std::string why;
  EXPECT_TRUE(IsValidScenarioPath("topology.backups." + std::to_string(kMaxVessels), &why))
      << why;
  EXPECT_FALSE(IsValidScenarioPath("topology.backups." + std::to_string(kMaxVessels + 1), &why));
  EXPECT_TRUE(HasSubstr(why, "is keyed by receiver id"));
}

TEST(SetScenarioPathTest, SetsALeafCreatingTheObject) {
  json doc = json::object();
  SetScenarioPath(&doc, "pv.sigma", 0.2, "test");
  EXPECT_EQ(doc, json::parse(R"({"pv": {"sigma": 0.2}})"));
  EXPECT_DOUBLE_EQ(ScenarioFromJson(doc, "t").pv.sigma, 0.2);
}

TEST(SetScenarioPathTest, CreatesFaultsOnADocumentWithoutThem) {
  json doc = json::object();
  SetScenarioPath(&doc, "faults[0].start", 12, "test");
  ASSERT_TRUE(doc["faults"].is_array());
  ASSERT_EQ(doc["faults"].size(), 1u);
  EXPECT_EQ(doc["faults"][0], json::parse(R"({"start": 12})"));
  // Missing required fields are the loader's business.
  EXPECT_EQ(ExpectInputError(doc).json_path(), "faults[0].type");

  SetScenarioPath(&doc, "faults[0].type", "bias", "test");
  SetScenarioPath(&doc, "faults[0].link", json::array({3, 6}), "test");
  SetScenarioPath(&doc, "faults[0].end", 20, "test");
  SetScenarioPath(&doc, "faults[0].magnitude", 1.0, "test");
  SetScenarioPath(&doc, "faults[0].link[0]", 5, "test");
  const Scenario s = ScenarioFromJson(doc, "t");
  EXPECT_EQ(s.faults[0].start, 12);
  EXPECT_EQ(s.faults[0].link, (std::array<int, 2>{5, 6}));

  // Setting faults[2] fills faults[1] with an empty object.
  SetScenarioPath(&doc, "faults[2].start", 1, "test");
  EXPECT_EQ(doc["faults"].size(), 3u);
  EXPECT_EQ(doc["faults"][1], json::object());
}

TEST(SetScenarioPathTest, ListElementOfAnOmittedKeyStartsFromTheDefault) {
  json doc = json::object();
  SetScenarioPath(&doc, "upper.Q[0]", 5, "test");
  EXPECT_EQ(doc["upper"]["Q"], json::array({5, 1, 1}));
  const Scenario s = ScenarioFromJson(doc, "t");
  EXPECT_EQ(s.upper.Q, (std::array<double, 3>{5, 1, 1}));

  json poses = json::object();
  SetScenarioPath(&poses, "initial.poses[2][1]", 3.5, "test");
  EXPECT_DOUBLE_EQ(ScenarioFromJson(poses, "t").initial_poses[2][1], 3.5);
  EXPECT_DOUBLE_EQ(ScenarioFromJson(poses, "t").initial_poses[3][1], 10.0);

  // One receiver's backups change; the other default backups stay.
  json backups = json::object();
  SetScenarioPath(&backups, "topology.backups.4", json::array({3}), "test");
  EXPECT_EQ(backups["topology"]["backups"], json::parse(R"({"4": [3], "6": [5]})"));

  // "uniform" becomes the explicit list it stands for.
  json velocities = json::object();
  SetScenarioPath(&velocities, "initial.velocities[1][0]", 0.5, "test");
  const Scenario v = ScenarioFromJson(velocities, "t");
  ASSERT_EQ(v.initial_velocities.size(), 6u);
  EXPECT_EQ(v.initial_velocities[1], (std::array<double, 3>{0.5, 0, 0}));
  EXPECT_EQ(v.initial_velocities[0], (std::array<double, 3>{1, 0, 0}));
}

TEST(SetScenarioPathTest, UnknownPathIsRejected) {
  json doc = json::object();
  try {
    SetScenarioPath(&doc, "pv.sigmaa", 0.2, "--set");
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "--set");
    EXPECT_EQ(e.json_path(), "pv.sigmaa");
    EXPECT_TRUE(HasSubstr(e.message(), "unknown scenario path"));
  }
  EXPECT_EQ(doc, json::object());
  EXPECT_THROW(SetScenarioPath(&doc, "faults[0].colour", 1, "test"), InputError);
}

TEST(SetScenarioPathTest, RefusesToDescendIntoAScalar) {
  json doc = json{{"upper", 3}, {"initial", {{"velocities", "still"}}}};
  const json before = doc;
  EXPECT_THROW(SetScenarioPath(&doc, "upper.Q[0]", 1, "test"), InputError);
  EXPECT_THROW(SetScenarioPath(&doc, "initial.velocities[0][0]", 1, "test"), InputError);
  EXPECT_EQ(doc, before);
}

TEST(ParseSetArgumentTest, BareWordIsAString) {
  const auto [path, value] = ParseSetArgument("algorithm=decentralized");
  EXPECT_EQ(path, "algorithm");
  EXPECT_EQ(value, json("decentralized"));
}

TEST(ParseSetArgumentTest, JsonValuesAreParsed) {
  const auto [path, value] = ParseSetArgument("pv.sigma=0.2");
  EXPECT_EQ(path, "pv.sigma");
  ASSERT_TRUE(value.is_number());
  EXPECT_DOUBLE_EQ(value.get<double>(), 0.2);
  EXPECT_EQ(ParseSetArgument("faults[0].link=[2,4]").second, json::array({2, 4}));
  EXPECT_EQ(ParseSetArgument("name=\"a=b\"").second, json("a=b"));
  EXPECT_EQ(ParseSetArgument("name=a=b").second, json("a=b"));
  EXPECT_EQ(ParseSetArgument("lower.np=null").second, json(nullptr));
}

TEST(ParseSetArgumentTest, MalformedArgumentsAreInputErrors) {
  for (const char* arg : {"pv.sigma", "=0.2", ""}) {
    try {
      ParseSetArgument(arg);
      ADD_FAILURE() << "no InputError for " << arg;
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), "--set");
      EXPECT_EQ(e.json_path(), arg);
    }
  }
}

using ReadJsonFileTest = TempDirTest;

TEST_F(ReadJsonFileTest, MissingFile) {
  const std::string file = (dir_ / "absent.json").string();
  try {
    ReadJsonFile(file);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), file);
    EXPECT_EQ(e.json_path(), "");
    EXPECT_TRUE(HasSubstr(e.message(), "cannot open"));
  }
  EXPECT_THROW(ReadJsonFile(dir_.string()), InputError);
}

TEST_F(ReadJsonFileTest, MalformedJsonNamesThePosition) {
  const std::string file = WriteFile("bad.json", "{\n  \"steps\": 10,\n  \"dt\": \n}\n");
  try {
    ReadJsonFile(file);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), file);
    EXPECT_EQ(e.json_path(), "");
    EXPECT_TRUE(HasSubstr(e.message(), "line 4")) << e.what();
    EXPECT_TRUE(HasSubstr(e.message(), "byte")) << e.what();
  }
  EXPECT_THROW(ReadJsonFile(WriteFile("empty.json", "")), InputError);
}

TEST_F(ReadJsonFileTest, DuplicateKeyIsNamed) {
  const std::string file =
      WriteFile("dup.json", R"({"faults": [{"start": 1}, {"start": 2, "start": 3}]})");
  try {
    ReadJsonFile(file);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.json_path(), "faults[1].start");
  }
  EXPECT_EQ(ReadJsonFile(WriteFile("ok.json", R"({"a": {"x": 1}, "b": {"x": 2}})"))["b"]["x"], 2);
}

using LoadScenarioTest = TempDirTest;

TEST_F(LoadScenarioTest, AppliesOverridesInOrder) {
  const std::string file = WriteFile("s.json", R"({"name": "base", "pv": {"sigma": 0.4}})");
  const Scenario s = LoadScenario(
      file, {"pv.sigma=0.3", "algorithm=decentralized", "pv.sigma=0.25", "upper.Q[2]=7"});
  EXPECT_EQ(s.name, "base");
  EXPECT_DOUBLE_EQ(s.pv.sigma, 0.25);
  EXPECT_EQ(s.algorithm, Algorithm::kDecentralized);
  EXPECT_EQ(s.upper.Q, (std::array<double, 3>{1, 1, 7}));
}

TEST_F(LoadScenarioTest, ErrorsNameTheirSource) {
  const std::string file = WriteFile("s.json", "{}");
  try {
    LoadScenario(file, {"pv.sigmaa=1"});
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "--set");
    EXPECT_EQ(e.json_path(), "pv.sigmaa");
  }
  try {
    LoadScenario(file, {"pv.sigma=-1"});
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), file);
    EXPECT_EQ(e.json_path(), "pv.sigma");
  }
}

using WriteJsonAtomicallyTest = TempDirTest;

TEST_F(WriteJsonAtomicallyTest, WritesParseableContentAndNoTempFile) {
  const std::string file = (dir_ / "out.json").string();
  const json doc = ScenarioToJson(Scenario{});
  WriteJsonAtomically(file, doc);
  EXPECT_EQ(ReadJsonFile(file), doc);
  std::ifstream in(file, std::ios::binary);
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  ASSERT_FALSE(text.empty());
  EXPECT_EQ(text.back(), '\n');
  // Overwriting works too.
  WriteJsonAtomically(file, json{{"schema", "x"}}, -1);
  EXPECT_EQ(ReadJsonFile(file), json({{"schema", "x"}}));
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir_)) {
    names.push_back(entry.path().filename().string());
  }
  EXPECT_EQ(names, std::vector<std::string>{"out.json"});
}

TEST_F(WriteJsonAtomicallyTest, FailureLeavesNothingBehind) {
  const std::string file = (dir_ / "missing_dir" / "out.json").string();
  EXPECT_THROW(WriteJsonAtomically(file, json::object()), std::runtime_error);
  // A target that is a directory: the rename fails and the temp file goes.
  const fs::path blocker = dir_ / "blocker";
  fs::create_directories(blocker / "child");
  EXPECT_THROW(WriteJsonAtomically(blocker.string(), json::object()), std::runtime_error);
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir_)) {
    names.push_back(entry.path().filename().string());
  }
  EXPECT_EQ(names, std::vector<std::string>{"blocker"});
}

TEST_F(WriteJsonAtomicallyTest, NeverReplacesANonRegularFile) {
  const fs::path fifo = dir_ / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_THROW(WriteJsonAtomically(fifo.string(), json::object()), std::runtime_error);
  EXPECT_TRUE(fs::is_fifo(fifo));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);
}

// The InputError CheckOutputFiles throws, or a failure.
InputError OutputError(const std::vector<std::string>& outputs,
                       const std::vector<std::string>& inputs) {
  try {
    CheckOutputFiles(outputs, inputs);
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError for output " << outputs[0];
  return InputError("", "", "");
}

using CheckOutputFilesTest = TempDirTest;

TEST_F(CheckOutputFilesTest, AnInputByPathOrInodeIsRefused) {
  const std::string input = WriteFile("in.json", "{}");
  const fs::path link = dir_ / "link.json";
  fs::create_hard_link(input, link);
  fs::create_directories(dir_ / "sub");
  EXPECT_TRUE(HasSubstr(OutputError({input}, {input}).message(), "is also an input"));
  EXPECT_TRUE(HasSubstr(OutputError({link.string()}, {input}).message(), "is also an input"));
  EXPECT_TRUE(HasSubstr(OutputError({(dir_ / "sub" / ".." / "in.json").string()}, {input}).message(),
                        "is also an input"));
  EXPECT_NO_THROW(CheckOutputFiles({(dir_ / "out.json").string(), "-"}, {input, "-"}));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 3);
}

TEST_F(CheckOutputFilesTest, TwoOutputsThatAreOneFileAreRefused) {
  const std::string out = (dir_ / "out.json").string();
  EXPECT_TRUE(HasSubstr(OutputError({out, out}, {}).message(), "another output"));
  EXPECT_TRUE(HasSubstr(OutputError({out, (dir_ / "." / "out.json").string()}, {}).message(),
                        "another output"));
}

TEST_F(CheckOutputFilesTest, DirectoriesDevicesAndUnwritablePlacesAreRefused) {
  fs::create_directories(dir_ / "sub");
  const fs::path fifo = dir_ / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_TRUE(HasSubstr(OutputError({(dir_ / "sub").string()}, {}).message(), "directory"));
  EXPECT_TRUE(HasSubstr(OutputError({"/dev/null"}, {}).message(), "device"));
  EXPECT_TRUE(HasSubstr(OutputError({fifo.string()}, {}).message(), "not a regular file"));
  EXPECT_TRUE(HasSubstr(OutputError({(dir_ / "no" / "x.json").string()}, {}).message(),
                        "no such directory"));
  EXPECT_TRUE(HasSubstr(OutputError({"/proc/usvdmpc_test.json"}, {}).message(), "cannot write"));
  // The probe file is gone again.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 2);
}

// --- Hostile JSON text --------------------------------------------------

// The InputError ParseJsonText throws, or a failure.
InputError TextError(const std::string& text) {
  try {
    ParseJsonText(text, "t.json");
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError for " << text.substr(0, 80);
  return InputError("", "", "");
}

std::string Nested(int depth, const std::string& inner = "") {
  return std::string(static_cast<size_t>(depth), '[') + inner + std::string(static_cast<size_t>(depth), ']');
}

TEST(ParseJsonTextTest, NestingBeyondTheCapIsRefusedWithItsPosition) {
  EXPECT_NO_THROW(ParseJsonText(Nested(kMaxJsonDepth), "t.json"));
  const InputError e = TextError("{\"a\":\n" + Nested(150000) + "}");
  EXPECT_EQ(e.file(), "t.json");
  EXPECT_EQ(e.json_path(), "");
  // '{' is level 1, so the 64th '[' is the 65th level: byte 6 + 64 = 70.
  EXPECT_EQ(e.message(), "lists and objects nested deeper than 64 levels (line 2, byte 70)");
  // Brackets in strings are text, also after an escaped quote.
  EXPECT_NO_THROW(ParseJsonText("[\"\\\"" + std::string(1000, '[') + "\"]", "t.json"));
  EXPECT_THROW(ParseOrderedJsonText(Nested(65), "t.json"), InputError);
}

TEST(ParseJsonTextTest, NumbersOutOfRangeNameTheirPathAndLine) {
  InputError e = TextError("{\"steps\": 3,\n \"dt\": 1e999}");
  EXPECT_EQ(e.json_path(), "dt");
  EXPECT_TRUE(HasSubstr(e.message(), "the number 1e999 is out of double's range (line 2")) << e.what();
  e = TextError(R"({"initial": {"poses": [[2, 8, 1], [2, -1e400, 1]]}})");
  EXPECT_EQ(e.json_path(), "initial.poses[1][1]");
  EXPECT_EQ(TextError("1e999").json_path(), "");
  // Large but finite numbers and integers beyond 64 bits (read as doubles)
  // are fine.
  EXPECT_EQ(ParseJsonText("1e308", "t").get<double>(), 1e308);
  EXPECT_NO_THROW(ParseJsonText("123456789012345678901234567890", "t"));
  try {
    ParseOrderedJsonText(R"({"grid": {"pv.sigma": [0.5, 1e999]}})", "w.json");
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& ordered) {
    EXPECT_EQ(ordered.json_path(), "grid.pv.sigma[1]");
  }
}

TEST(ParseJsonTextTest, MalformedTextAndDuplicatesStayInputErrors) {
  EXPECT_TRUE(HasSubstr(TextError("{\"a\": }").message(), "malformed JSON (byte 7)"));
  EXPECT_EQ(TextError(R"({"pv": {"sigma": 1, "sigma": 2}})").json_path(), "pv.sigma");
  EXPECT_TRUE(HasSubstr(TextError("\"\xff\"").message(), "malformed JSON"));
}

TEST_F(ReadJsonFileTest, DeepAndHugeFilesAreInputErrorsNamingTheFile) {
  const std::string deep = WriteFile("deep.json", "{\"name\": " + Nested(150000) + "}");
  try {
    ReadJsonFile(deep);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), deep);
    EXPECT_TRUE(HasSubstr(e.message(), "nested deeper than 64 levels"));
  }
  // The crash of the review: --set copies the document it edits.
  EXPECT_THROW(LoadScenario(deep, {"name=x"}), InputError);
  EXPECT_THROW(LoadScenario(WriteFile("huge.json", "{\"dt\": 1e999}")), InputError);
  EXPECT_THROW(ReadJsonFile("/dev/null"), InputError);  // a device, not read
}

TEST(ParseSetArgumentTest, HostileValuesAreInputErrors) {
  const auto error = [](const std::string& arg) {
    try {
      ParseSetArgument(arg);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no InputError");
  };
  EXPECT_EQ(error("name=\xff"), "--set: the argument is not valid UTF-8 (byte 6)");
  EXPECT_EQ(error("na\xc3me=x"), "--set: the argument is not valid UTF-8 (byte 3)");
  EXPECT_EQ(error("dt=1e999"), "--set: dt: the number 1e999 is out of double's range");
  EXPECT_TRUE(HasSubstr(error("name=" + Nested(100000)), "--set: name: the value has lists and objects nested deeper than 64"));
  EXPECT_EQ(ParseSetArgument("name=caf\xc3\xa9").second, json("caf\xc3\xa9"));
}

TEST(Utf8Test, ValidAndInvalidSequences) {
  size_t bad = 0;
  EXPECT_TRUE(IsValidUtf8(""));
  EXPECT_TRUE(IsValidUtf8("plain ascii"));
  EXPECT_TRUE(IsValidUtf8("\xcf\x83 = 0.5, \xe2\x86\x92, \xf0\x9f\x9a\xa2"));  // σ, →, 🚢
  for (const auto& [text, at] : std::vector<std::pair<std::string, size_t>>{
           {"\xff", 0},
           {"ab\x80", 2},               // a lone continuation byte
           {"a\xc3", 1},                // cut short
           {"\xc0\xaf", 0},             // overlong '/'
           {"\xed\xa0\x80", 0},         // a UTF-16 surrogate
           {"\xf4\x90\x80\x80", 0},     // beyond U+10FFFF
           {"ok\xe2\x28\xa1", 2}}) {    // a bad continuation
    EXPECT_FALSE(IsValidUtf8(text, &bad)) << at;
    EXPECT_EQ(bad, at);
  }
}

TEST(InputErrorTest, LongKeysAndValuesAreCutInTheMessage) {
  const std::string key(200000, 'k');
  const InputError e = ExpectInputError(json{{key, 1}});
  EXPECT_EQ(e.json_path(), key);  // the error keeps it whole
  EXPECT_LT(std::string(e.what()).size(), 400u);
  EXPECT_TRUE(HasSubstr(e.what(), "...(199840 more bytes): unknown key"));
  EXPECT_EQ(ElideForMessage("short"), "short");
  // Never inside a UTF-8 sequence: "é" is 2 bytes at 119-120.
  EXPECT_EQ(ElideForMessage(std::string(119, 'a') + "\xc3\xa9" + "bbb", 120),
            std::string(119, 'a') + "...(5 more bytes)");
}

// --- Limits a user means ---------------------------------------------------

// A fleet of n vessels in a tree (the leader sends to 2..8, vessel i - 7 to
// i), with horizons np/nc.
json Fleet(int n, int steps, int np, int nc) {
  json offsets = json::array(), poses = json::array(), edges = json::array();
  for (int i = 0; i < n; ++i) {
    const double x = i == 0 ? 0.0 : -(1 + (i - 1) / 8), y = i == 0 ? 0.0 : (i - 1) % 8 - 3.5;
    offsets.push_back({x, y});
    poses.push_back({2 + x, 8 + y, 0.5});
    if (i > 0) edges.push_back({i < 8 ? 1 : i - 6, i + 1});
  }
  return {{"steps", steps},
          {"horizon", {{"np", np}, {"nc", nc}}},
          {"formation", {{"offsets", offsets}}},
          {"initial", {{"poses", poses}}},
          {"topology", {{"edges", edges}, {"backups", json::object()}}}};
}

TEST(ScenarioLimitsTest, TheCapsAllowWhatAUserMeans) {
  const Scenario s = ScenarioFromJson(Fleet(50, 1000, 20, 19), "t");
  EXPECT_EQ(s.num_vessels(), 50);
  EXPECT_EQ(s.horizon.np, 20);
  EXPECT_EQ(s.horizon.nc, 19);
  EXPECT_NO_THROW(ScenarioFromJson(Fleet(kMaxVessels, 100, kMaxHorizon, kMaxControlHorizon), "t"));
  EXPECT_NO_THROW(ScenarioFromJson(DefaultsWith("steps", kMaxSteps), "t"));
  EXPECT_NO_THROW(ScenarioFromJson(DefaultsWith("lower.substeps", kMaxLowerSubsteps), "t"));
  // The finest integrator step allowed: 2 s / 100000.
  EXPECT_NO_THROW(ScenarioFromJson(json{{"steps", 3}, {"integrator_dt", 2e-5}}, "t"));
}

TEST(ScenarioLimitsTest, BeyondACapTheErrorNamesIt) {
  const std::vector<std::tuple<std::string, json, std::string>> cases = {
      {"steps", 100000, "must be at most 10000 (the cap on steps"},
      {"horizon.np", 50, "must be at most 30 (the cap on horizon.np"},
      {"horizon.nc", 21, "must be at most 20 (the cap on horizon.nc"},
      {"lower.np", 31, "must be at most 30 (the cap on lower.np"},
      {"lower.substeps", 1000, "must be at most 100 (the cap on lower.substeps"},
      {"integrator_dt", 1e-10, "(the cap of 100000 RK4 steps per lower-layer period)"},
      {"integrator_dt", 1e-7, "must be at least dt / lower.substeps / 100000 = 2e-05"},
  };
  for (const auto& [path, value, text] : cases) {
    const InputError e = ExpectInputError(DefaultsWith(path, value));
    EXPECT_EQ(e.json_path(), path) << value;
    EXPECT_TRUE(HasSubstr(e.message(), text)) << path;
  }
  json many_faults = json::object();
  many_faults["faults"] = json::array();
  for (int k = 0; k <= kMaxFaults; ++k) {
    many_faults["faults"].push_back(
        {{"type", "bias"}, {"link", {2, 4}}, {"start", 1}, {"end", 2}, {"magnitude", 1}});
  }
  EXPECT_TRUE(HasSubstr(ExpectInputError(many_faults).message(), "at most 1000 faults (the cap"));
  json too_many = Fleet(kMaxVessels + 1, 5, 5, 4);
  EXPECT_TRUE(HasSubstr(ExpectInputError(too_many).message(), "at most 64 vessels (the cap"));
}

TEST(ScenarioLimitsTest, TheWholeTrialIsBounded) {
  // Each value within its cap, the product hours of solving.
  const InputError work = ExpectInputError(Fleet(64, 10000, 30, 20));
  EXPECT_EQ(work.json_path(), "");
  EXPECT_TRUE(HasSubstr(work.message(), "10000 x 64 x (12000 + 12000) = 1.536e+10, is above the "
                                        "cap of 1e+10 per trial"))
      << work.message();
  // Each lower substep multiplies the lower layer's share; CyberShip II's
  // prediction takes RK4 steps of 0.25 s, 8 per 2-s period.
  json cs2 = Fleet(64, 2000, 30, 20);
  cs2["vessel"] = "cybership2";
  EXPECT_TRUE(HasSubstr(ExpectInputError(cs2).message(), "2000 x 64 x (12000 + 96000)"));
  // The plant's RK4 steps: a fine step on a long trial of many vessels.
  json fine = Fleet(64, 10000, 5, 4);
  fine["integrator_dt"] = 2e-4;  // 10000 steps per period
  const InputError rk4 = ExpectInputError(fine);
  EXPECT_EQ(rk4.json_path(), "integrator_dt");
  EXPECT_TRUE(HasSubstr(rk4.message(), "6.4e+09 RK4 steps")) << rk4.message();
}

}  // namespace
}  // namespace usvdmpc
