// The scenario reader's top level (the sections in src/io/reader_*.cc): the
// document's keys in order, the values every section reads, the checks of a
// whole trial, and the public entry points of include/usvdmpc/io/scenario_io.h.
#include "usvdmpc/io/scenario_io.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "io/reader_common.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc::internal {

std::string Describe(const json& v) {
  switch (v.type()) {
    case json::value_t::string: {
      std::string text = v.dump();
      if (text.size() > 40) text = text.substr(0, 37) + "...\"";
      return "string " + text;
    }
    case json::value_t::boolean:
      return std::string("boolean ") + (v.get<bool>() ? "true" : "false");
    case json::value_t::null:
      return "null";
    case json::value_t::object:
      return "an object";
    case json::value_t::array:
      return "a list";
    default:
      return v.dump();
  }
}

std::string FormatNumber(double x) { return json(x).dump(); }

std::string FormatCount(double x) {
  char text[32];
  if (x < 1e7 && std::floor(x) == x) {
    std::snprintf(text, sizeof text, "%.0f", x);
  } else {
    std::snprintf(text, sizeof text, "%.4g", x);
  }
  return text;
}

Scenario ScenarioParser::Parse(const json& doc) {
  generated_formation_ = false;
  if (!doc.is_object()) {
    Fail("", "a scenario must be a JSON object, got " + Describe(doc));
  }
  CheckKeys(doc, "",
            {"name", "steps", "dt", "plant", "vessel", "length_unit", "integrator_dt",
             "algorithm", "horizon", "upper", "lower", "reference", "formation", "initial",
             "topology", "pv", "disturbance", "sensing", "network", "faults", "controller",
             "vessels", "success"});
  Scenario s;
  if (const json* v = Find(doc, "name")) s.name = String(*v, "name");
  if (const json* v = Find(doc, "steps")) s.steps = Capped(*v, "steps", 1, kMaxSteps);
  if (const json* v = Find(doc, "dt")) s.dt = Positive(*v, "dt");
  if (const json* v = Find(doc, "plant")) s.plant = Enum(*v, "plant", kPlants);
  if (const json* v = Find(doc, "vessel")) {
    s.vessel = String(*v, "vessel");
    // Checked here rather than through vessel.h so that loading a scenario
    // does not construct vessel models.
    if (!IsKnownVesselPreset(s.vessel)) {
      Fail("vessel", "unknown vessel preset \"" + s.vessel + "\" (expected \"paper\" or " +
                         "\"cybership2\")");
    }
  }
  // The preset owns its physics: bounds and length unit, unless the file
  // sets them below.
  {
    const VesselModel preset = MakeVesselModel(s.vessel);
    for (int i = 0; i < 3; ++i) {
      s.upper.input_min[i] = preset.velocity_min[i];
      s.upper.input_max[i] = preset.velocity_max[i];
    }
    for (int i = 0; i < 2; ++i) {
      s.lower.input_min[i] = preset.tau_min[i];
      s.lower.input_max[i] = preset.tau_max[i];
    }
    s.length_unit = preset.length_unit;
  }
  if (const json* v = FindSet(doc, "length_unit")) {
    s.length_unit = String(*v, "length_unit");
    if (s.length_unit.empty() || s.length_unit.size() > 16 ||
        !std::all_of(s.length_unit.begin(), s.length_unit.end(),
                     [](char c) { return std::isalpha(static_cast<unsigned char>(c)); })) {
      Fail("length_unit", "expected a short name of letters (\"m\", \"L\"), got " +
                              Describe(*v));
    }
  }
  if (const json* v = Find(doc, "algorithm")) {
    s.algorithm = Enum(*v, "algorithm", kAlgorithms);
  }
  if (const json* v = Find(doc, "horizon")) ParseHorizon(*v, &s.horizon);
  if (const json* v = Find(doc, "upper")) ParseUpper(*v, &s.upper);
  if (const json* v = Find(doc, "lower")) ParseLower(*v, s.horizon, &s.lower);
  CheckLowerHorizonDefaults(s);
  ParseIntegratorDt(Find(doc, "integrator_dt"), &s);
  if (const json* v = Find(doc, "reference")) ParseReference(*v, &s.reference);
  if (const json* v = Find(doc, "formation")) ParseFormation(*v, &s);
  ParseInitial(Find(doc, "initial"), &s);
  ParseTopology(Find(doc, "topology"), &s);
  if (const json* v = Find(doc, "pv")) ParsePv(*v, &s.pv);
  if (const json* v = Find(doc, "disturbance")) ParseDisturbance(*v, &s.disturbance);
  if (const json* v = Find(doc, "sensing")) ParseSensing(*v, &s.sensing);
  if (const json* v = Find(doc, "network")) ParseNetwork(*v, &s);
  if (const json* v = Find(doc, "faults")) ParseFaults(*v, &s);
  if (const json* v = Find(doc, "controller")) ParseController(*v, "controller", &s.controller);
  if (const json* v = Find(doc, "vessels")) {
    ParseVessels(*v, FindSet(doc, "length_unit") != nullptr, &s);
  }
  if (const json* v = Find(doc, "success")) ParseSuccess(*v, &s.success);
  CheckTrialWork(s);
  CheckLowerSolver(s);
  return s;
}

// Requires an object whose keys are all in `allowed`.
void ScenarioParser::CheckKeys(const json& v,
                               const std::string& path,
                               std::initializer_list<const char*> allowed) const {
  if (!v.is_object()) Fail(path, "expected an object, got " + Describe(v));
  for (const auto& item : v.items()) {
    const bool known = std::any_of(allowed.begin(), allowed.end(),
                                   [&](const char* k) { return item.key() == k; });
    if (!known) Fail(Child(path, item.key()), "unknown key");
  }
}

void ScenarioParser::CheckKeys(const json& v,
                               const std::string& path,
                               const std::vector<std::string>& allowed) const {
  if (!v.is_object()) Fail(path, "expected an object, got " + Describe(v));
  for (const auto& item : v.items()) {
    if (std::find(allowed.begin(), allowed.end(), item.key()) == allowed.end()) {
      Fail(Child(path, item.key()), "unknown key");
    }
  }
}

const json& ScenarioParser::List(const json& v, const std::string& path) const {
  if (!v.is_array()) Fail(path, "expected a list, got " + Describe(v));
  return v;
}

std::string ScenarioParser::String(const json& v, const std::string& path) const {
  if (!v.is_string()) Fail(path, "expected a string, got " + Describe(v));
  return v.get<std::string>();
}

bool ScenarioParser::Boolean(const json& v, const std::string& path) const {
  if (!v.is_boolean()) Fail(path, "expected true or false, got " + Describe(v));
  return v.get<bool>();
}

double ScenarioParser::Number(const json& v, const std::string& path) const {
  if (!v.is_number()) Fail(path, "expected a number, got " + Describe(v));
  const double x = v.get<double>();
  if (!std::isfinite(x)) Fail(path, "must be a finite number");
  return x;
}

double ScenarioParser::Positive(const json& v, const std::string& path) const {
  const double x = Number(v, path);
  if (!(x > 0.0)) Fail(path, "must be > 0, got " + FormatNumber(x));
  return x;
}

double ScenarioParser::NonNegative(const json& v, const std::string& path) const {
  const double x = Number(v, path);
  if (x < 0.0) Fail(path, "must be >= 0, got " + FormatNumber(x));
  return x;
}

// An integer in [lo, hi]; a float is accepted when it is integral (10.0),
// since sweeps may draw integers through floating-point arithmetic.
int ScenarioParser::Integer(const json& v, const std::string& path, int lo, int hi) const {
  if (!v.is_number()) Fail(path, "expected an integer, got " + Describe(v));
  double value = 0.0;
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    value = u > static_cast<std::uint64_t>(std::numeric_limits<int>::max())
                ? static_cast<double>(std::numeric_limits<int>::max()) + 1.0
                : static_cast<double>(u);
  } else if (v.is_number_integer()) {
    value = static_cast<double>(v.get<std::int64_t>());
  } else {
    value = v.get<double>();
    if (!std::isfinite(value) || std::floor(value) != value) {
      Fail(path, "expected an integer, got " + v.dump());
    }
  }
  if (value < lo || value > hi) {
    std::string range;
    if (hi == std::numeric_limits<int>::max()) {
      range = "must be at least " + std::to_string(lo);
    } else {
      range = "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
    }
    Fail(path, range + ", got " + v.dump());
  }
  return static_cast<int>(value);
}

// An integer in [lo, cap] where cap is one of the tool's limits: the
// message says so.
int ScenarioParser::Capped(const json& v, const std::string& path, int lo, int cap) const {
  if (v.is_number() && v.get<double>() > cap) {
    Fail(path, "must be at most " + std::to_string(cap) + " (the cap on " + path +
                   "; see experiments/README.md), got " + v.dump());
  }
  return Integer(v, path, lo, cap);
}

// The reference lower solver predicts one RK4 step per lower period; a
// controller model that needs shorter steps (CyberShip II: 0.25 s) cannot
// use it at this period.
void ScenarioParser::CheckLowerSolver(const Scenario& s) const {
  if (s.HasFleetWideVessels()) CheckLowerSolverFor(s, s.controller.vessel.value_or(s.vessel), "");
  for (std::size_t k = 0; k < s.vessel_classes.size(); ++k) {
    const VesselClassConfig& c = s.vessel_classes[k];
    CheckLowerSolverFor(s, c.controller.vessel.value_or(c.vessel),
                        " (the controller of " + Element("vessels", k) + ")");
  }
}

void ScenarioParser::CheckLowerSolverFor(const Scenario& s, const std::string& vessel,
                                         const std::string& whose) const {
  if (s.lower.solver != SolverBackend::kReference) return;
  const double max_step = MakeVesselModel(vessel).max_prediction_step_s;
  const double period = s.dt / s.lower.substeps;
  if (max_step > 0.0 && period > max_step * (1.0 + 1e-9)) {
    std::ostringstream why;
    why << "\"reference\" predicts one RK4 step per lower period, and the period dt / "
           "lower.substeps = " << period << " s is longer than the " << max_step
        << " s the controller's vessel \"" << vessel << "\"" << whose
        << " allows: use \"ceres\" or "
        << "lower.substeps >= " << static_cast<int>(std::ceil(s.dt / max_step - 1e-9));
    Fail("lower.solver", why.str());
  }
}

// The bounds on a whole trial (io/scenario_limits.h): the plant's RK4 steps
// and the layer solves' work, each computed in floating point so that
// nothing overflows on the way.
void ScenarioParser::CheckTrialWork(const Scenario& s) const {
  const double vessel_steps = static_cast<double>(s.steps) * s.num_vessels();
  const double lower_period = s.dt / s.lower.substeps;
  const double rk4_per_period = std::max(1.0, std::round(lower_period / s.integrator_step()));
  const double rk4 = vessel_steps * s.lower.substeps * rk4_per_period;
  if (rk4 > kMaxTrialIntegratorSteps) {
    Fail("integrator_dt",
         "the plant would take " + FormatCount(rk4) +
             " RK4 steps, steps x vessels x lower.substeps x (dt / lower.substeps / "
             "integrator_dt) = " + std::to_string(s.steps) + " x " +
             std::to_string(s.num_vessels()) + " x " + std::to_string(s.lower.substeps) + " x " +
             FormatCount(rk4_per_period) + ", above the cap of " +
             FormatCount(kMaxTrialIntegratorSteps) + " per trial");
  }
  // The longest lower-layer prediction of any class (its RK4 steps per
  // prediction step m).
  double m = 1.0;
  const auto steps_of = [&](const std::string& vessel) {
    const double max_step = MakeVesselModel(vessel).max_prediction_step_s;
    if (max_step > 0.0) m = std::max(m, std::ceil(lower_period / max_step - 1e-9));
  };
  if (s.HasFleetWideVessels()) {
    steps_of(s.vessel);
    steps_of(s.controller.vessel.value_or(s.vessel));
  }
  for (const VesselClassConfig& c : s.vessel_classes) {
    steps_of(c.vessel);
    steps_of(c.controller.vessel.value_or(c.vessel));
  }
  const double upper = static_cast<double>(s.horizon.np) * s.horizon.nc * s.horizon.nc;
  const double lower = s.lower.substeps * m * s.lower_np() * s.lower_nc() * s.lower_nc();
  const double work = vessel_steps * (upper + lower);
  if (work > kMaxTrialWork) {
    Fail("", "the trial's estimated solver work, steps x vessels x (N_p N_c^2 + "
             "lower.substeps x m x N_p,lower N_c,lower^2) = " + std::to_string(s.steps) + " x " +
             std::to_string(s.num_vessels()) + " x (" + FormatCount(upper) + " + " +
             FormatCount(lower) + ") = " + FormatCount(work) + ", is above the cap of " +
             FormatCount(kMaxTrialWork) + " per trial (hours of solving; m is the lower " +
             "layer's RK4 steps per prediction step): use fewer steps, vessels or lower " +
             "substeps, or shorter horizons");
  }
}

}  // namespace usvdmpc::internal

namespace usvdmpc {

using nlohmann::json;

Scenario ScenarioFromJson(const json& doc, const std::string& source) {
  return internal::ScenarioParser(source).Parse(doc);
}

std::vector<std::array<int, 2>> ResolvedEdges(const json& doc, const std::string& source) {
  json part = json::object();
  if (doc.is_object()) {
    for (const char* key : {"formation", "topology", "reference"}) {
      if (doc.contains(key)) part[key] = doc[key];
    }
  }
  // Poses at the slots, whatever the document lists: only the links matter.
  part["initial"] = {{"near_slots", {{"spread", 0.0}}}};
  return ScenarioFromJson(part, source).topology.edges;
}

std::vector<std::string> ScenarioWarnings(const Scenario& s) {
  std::vector<std::string> out;
  const std::string unit = s.length_unit + "/s";
  char text[320];
  // The fleet-wide vessels (when some vessel is in no class), then each class.
  std::set<std::string> warned;  // presets whose hull was named already
  const bool fleet_wide = s.HasFleetWideVessels();
  for (int k = fleet_wide ? -1 : 0; k < static_cast<int>(s.vessel_classes.size()); ++k) {
    const std::string vessel = k < 0 ? s.vessel : s.vessel_classes[k].vessel;
    const double surge_max = k < 0 ? s.upper.input_max[0] : s.vessel_classes[k].upper_input_max[0];
    const std::string bound =
        k < 0 ? std::string("upper.input_max[0]")
              : "vessels[" + std::to_string(k) + "].upper.input_max[0]";
    const VesselModel v = MakeVesselModel(vessel);
    if (s.reference.speed > v.max_steady_speed && warned.insert(vessel).second) {
      std::snprintf(text, sizeof text,
                    "reference.speed: %g %s is above what the %s hull reaches at full thrust "
                    "(%.3g %s steady)",
                    s.reference.speed, unit.c_str(), vessel.c_str(), v.max_steady_speed,
                    unit.c_str());
      out.emplace_back(text);
    }
    if (s.reference.speed > surge_max) {
      std::snprintf(text, sizeof text,
                    "reference.speed: %g %s is above the upper layer's surge bound %s = %g",
                    s.reference.speed, unit.c_str(), bound.c_str(), surge_max);
      out.emplace_back(text);
    }
  }
  return out;
}

Scenario LoadScenario(const std::string& file, const std::vector<std::string>& sets) {
  json doc = ReadJsonFile(file);
  for (const std::string& arg : sets) {
    auto [path, value] = ParseSetArgument(arg);
    SetScenarioPath(&doc, path, value, "--set");
  }
  return ScenarioFromJson(doc, file);
}

}  // namespace usvdmpc
