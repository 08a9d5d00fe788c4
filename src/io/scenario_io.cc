#include "usvdmpc/io/scenario_io.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <initializer_list>
#include <limits>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "base/json_detail.h"
#include "usvdmpc/model/formation.h"
#include "usvdmpc/net/topology.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {

using nlohmann::json;
using internal::Child;
using internal::Element;
using internal::ErrorLocator;
using internal::TooDeepAt;
using internal::TooDeepMessage;

namespace {

// Largest list index a path may name (faults[k] and friends); a typo such as
// faults[100000000] would otherwise allocate that many elements.
constexpr std::size_t kMaxPathIndex = 9999;

// A short rendering of a value for messages: `string "ten"`, `2.5`, `a list`.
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

// A count or a cap: 120000, 1.536e+10.
std::string FormatCount(double x) {
  char text[32];
  if (x < 1e7 && std::floor(x) == x) {
    std::snprintf(text, sizeof text, "%.0f", x);
  } else {
    std::snprintf(text, sizeof text, "%.4g", x);
  }
  return text;
}

// ---------------------------------------------------------------------------
// Strict reading of a scenario document.

class ScenarioParser {
 public:
  explicit ScenarioParser(const std::string& source) : source_(source) {}

  Scenario Parse(const json& doc) {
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

 private:
  static constexpr std::array<PlantMode, 2> kPlants{PlantMode::kKinematic, PlantMode::kDynamic};
  static constexpr std::array<Algorithm, 3> kAlgorithms{Algorithm::kDmpcPv, Algorithm::kDmpcNoPv,
                                                        Algorithm::kDecentralized};
  static constexpr std::array<UpperKinematics, 2> kKinematics{UpperKinematics::kNonlinear,
                                                              UpperKinematics::kFrozenHeading};
  static constexpr std::array<LowerReference, 2> kLowerReferences{LowerReference::kFirst,
                                                                  LowerReference::kPlan};
  static constexpr std::array<InputReference, 3> kInputReferences{
      InputReference::kSteadyState, InputReference::kClipped, InputReference::kZero};
  static constexpr std::array<SolverBackend, 2> kSolvers{SolverBackend::kCeres,
                                                         SolverBackend::kReference};
  static constexpr std::array<ResidualComponents, 2> kResiduals{ResidualComponents::kXY,
                                                                ResidualComponents::kY};
  static constexpr std::array<DetectorKind, 3> kDetectors{
      DetectorKind::kThreshold, DetectorKind::kCusum, DetectorKind::kWindow};
  static constexpr std::array<OutOfOrder, 2> kOutOfOrder{OutOfOrder::kDiscard, OutOfOrder::kHold};
  static constexpr std::array<FaultType, 7> kFaultTypes{
      FaultType::kBias, FaultType::kRamp,     FaultType::kNoise,      FaultType::kReplay,
      FaultType::kDrop, FaultType::kActuator, FaultType::kCompromised};

  [[noreturn]] void Fail(const std::string& path, const std::string& message) const {
    throw InputError(source_, path, message);
  }

  static const json* Find(const json& object, const char* key) {
    const auto it = object.find(key);
    return it == object.end() ? nullptr : &*it;
  }

  // Requires an object whose keys are all in `allowed`.
  void CheckKeys(const json& v,
                 const std::string& path,
                 std::initializer_list<const char*> allowed) const {
    if (!v.is_object()) Fail(path, "expected an object, got " + Describe(v));
    for (const auto& item : v.items()) {
      const bool known = std::any_of(allowed.begin(), allowed.end(),
                                     [&](const char* k) { return item.key() == k; });
      if (!known) Fail(Child(path, item.key()), "unknown key");
    }
  }

  const json& List(const json& v, const std::string& path) const {
    if (!v.is_array()) Fail(path, "expected a list, got " + Describe(v));
    return v;
  }

  std::string String(const json& v, const std::string& path) const {
    if (!v.is_string()) Fail(path, "expected a string, got " + Describe(v));
    return v.get<std::string>();
  }

  bool Boolean(const json& v, const std::string& path) const {
    if (!v.is_boolean()) Fail(path, "expected true or false, got " + Describe(v));
    return v.get<bool>();
  }

  double Number(const json& v, const std::string& path) const {
    if (!v.is_number()) Fail(path, "expected a number, got " + Describe(v));
    const double x = v.get<double>();
    if (!std::isfinite(x)) Fail(path, "must be a finite number");
    return x;
  }

  double Positive(const json& v, const std::string& path) const {
    const double x = Number(v, path);
    if (!(x > 0.0)) Fail(path, "must be > 0, got " + FormatNumber(x));
    return x;
  }

  double NonNegative(const json& v, const std::string& path) const {
    const double x = Number(v, path);
    if (x < 0.0) Fail(path, "must be >= 0, got " + FormatNumber(x));
    return x;
  }

  // An integer in [lo, hi]; a float is accepted when it is integral (10.0),
  // since sweeps may draw integers through floating-point arithmetic.
  int Integer(const json& v, const std::string& path, int lo, int hi) const {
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
  int Capped(const json& v, const std::string& path, int lo, int cap) const {
    if (v.is_number() && v.get<double>() > cap) {
      Fail(path, "must be at most " + std::to_string(cap) + " (the cap on " + path +
                     "; see experiments/README.md), got " + v.dump());
    }
    return Integer(v, path, lo, cap);
  }

  template <typename E, std::size_t K>
  E Enum(const json& v, const std::string& path, const std::array<E, K>& values) const {
    const std::string text = String(v, path);
    std::string choices;
    for (E e : values) {
      if (text == ToString(e)) return e;
      choices += (choices.empty() ? "\"" : ", \"") + std::string(ToString(e)) + "\"";
    }
    Fail(path, "unknown value \"" + text + "\" (expected one of " + choices + ")");
  }

  template <std::size_t K>
  std::array<double, K> Vector(const json& v, const std::string& path) const {
    List(v, path);
    if (v.size() != K) {
      Fail(path, "expected a list of " + std::to_string(K) + " numbers, got " +
                     std::to_string(v.size()) + " entries");
    }
    std::array<double, K> out{};
    for (std::size_t i = 0; i < K; ++i) out[i] = Number(v[i], Element(path, i));
    return out;
  }

  template <std::size_t K>
  std::array<double, K> Weights(const json& v, const std::string& path) const {
    std::array<double, K> w = Vector<K>(v, path);
    for (std::size_t i = 0; i < K; ++i) {
      if (w[i] < 0.0) Fail(Element(path, i), "a weight must be >= 0, got " + FormatNumber(w[i]));
    }
    return w;
  }

  template <std::size_t K>
  void CheckBounds(const std::array<double, K>& lo,
                   const std::array<double, K>& hi,
                   const std::string& section) const {
    for (std::size_t i = 0; i < K; ++i) {
      // Equal bounds hold the component fixed (an unactuated sway).
      if (!(lo[i] <= hi[i])) {
        Fail(Element(section + ".input_min", i),
             "must not exceed " + Element(section + ".input_max", i) + " = " +
                 FormatNumber(hi[i]) + ", got " + FormatNumber(lo[i]));
      }
    }
  }

  void ParseHorizon(const json& v, HorizonConfig* h) const {
    CheckKeys(v, "horizon", {"np", "nc"});
    if (const json* x = Find(v, "np")) h->np = Capped(*x, "horizon.np", 1, kMaxHorizon);
    const int nc_max = std::min(h->np, kMaxControlHorizon);
    if (const json* x = Find(v, "nc")) {
      Capped(*x, "horizon.nc", 1, kMaxControlHorizon);
      h->nc = Integer(*x, "horizon.nc", 1, nc_max);
    } else if (h->nc > nc_max) {
      Fail("horizon.nc", "the default " + std::to_string(h->nc) +
                             " exceeds horizon.np = " + std::to_string(h->np) + "; set horizon.nc");
    }
  }

  void ParseUpper(const json& v, UpperConfig* u) const {
    CheckKeys(v, "upper",
              {"Q", "R", "F", "G", "terminal", "rate", "input_min", "input_max", "kinematics",
               "solver"});
    if (const json* x = Find(v, "Q")) u->Q = Weights<3>(*x, "upper.Q");
    if (const json* x = Find(v, "R")) u->R = Weights<3>(*x, "upper.R");
    if (const json* x = Find(v, "F")) u->F = Weights<3>(*x, "upper.F");
    if (const json* x = Find(v, "G")) u->G = Weights<3>(*x, "upper.G");
    if (const json* x = Find(v, "terminal")) u->terminal = Weights<3>(*x, "upper.terminal");
    if (const json* x = Find(v, "rate")) u->rate = Weights<3>(*x, "upper.rate");
    if (const json* x = Find(v, "input_min")) u->input_min = Vector<3>(*x, "upper.input_min");
    if (const json* x = Find(v, "input_max")) u->input_max = Vector<3>(*x, "upper.input_max");
    CheckBounds(u->input_min, u->input_max, "upper");
    if (const json* x = Find(v, "kinematics")) {
      u->kinematics = Enum(*x, "upper.kinematics", kKinematics);
    }
    if (const json* x = Find(v, "solver")) u->solver = Enum(*x, "upper.solver", kSolvers);
  }

  void ParseLower(const json& v, const HorizonConfig& horizon, LowerConfig* l) const {
    CheckKeys(v, "lower",
              {"Q", "R", "input_min", "input_max", "substeps", "reference", "input_reference", "np",
               "nc", "solver"});
    if (const json* x = Find(v, "Q")) l->Q = Weights<3>(*x, "lower.Q");
    if (const json* x = Find(v, "R")) l->R = Weights<2>(*x, "lower.R");
    if (const json* x = Find(v, "input_min")) l->input_min = Vector<2>(*x, "lower.input_min");
    if (const json* x = Find(v, "input_max")) l->input_max = Vector<2>(*x, "lower.input_max");
    CheckBounds(l->input_min, l->input_max, "lower");
    if (const json* x = Find(v, "substeps")) {
      l->substeps = Capped(*x, "lower.substeps", 1, kMaxLowerSubsteps);
    }
    if (const json* x = Find(v, "reference")) {
      l->reference = Enum(*x, "lower.reference", kLowerReferences);
    }
    if (const json* x = FindSet(v, "input_reference")) {
      l->input_reference = Enum(*x, "lower.input_reference", kInputReferences);
    }
    if (const json* x = Find(v, "solver")) l->solver = Enum(*x, "lower.solver", kSolvers);
    if (const json* x = Find(v, "np"); x && !x->is_null()) {
      l->np = Capped(*x, "lower.np", 1, kMaxHorizon);
    }
    const int np = l->np ? *l->np : horizon.np;
    if (const json* x = Find(v, "nc"); x && !x->is_null()) {
      Capped(*x, "lower.nc", 1, kMaxControlHorizon);
      l->nc = Integer(*x, "lower.nc", 1, std::min(np, kMaxControlHorizon));
    }
  }

  // lower.nc inherits horizon.nc when absent; that inherited value must still
  // fit the lower layer's own prediction horizon.
  void CheckLowerHorizonDefaults(const Scenario& s) const {
    if (!s.lower.nc && s.lower_nc() > s.lower_np()) {
      Fail("lower.np", "must be at least the control horizon lower.nc inherits from horizon.nc (" +
                           std::to_string(s.horizon.nc) + "), got " + std::to_string(s.lower_np()) +
                           "; set lower.nc as well");
    }
  }

  void ParseIntegratorDt(const json* v, Scenario* s) const {
    const double lower_period = s->dt / s->lower.substeps;
    // Relative slack so that e.g. integrator_dt 0.1 with dt 0.3 and 3
    // substeps (0.09999999999999999) is not refused over rounding.
    const double limit = lower_period * (1.0 + 1e-9);
    if (v && !v->is_null()) {
      const double h = Positive(*v, "integrator_dt");
      if (h > limit) {
        Fail("integrator_dt", "must not exceed the lower-layer period dt / lower.substeps = " +
                                  FormatNumber(lower_period) + ", got " + FormatNumber(h));
      }
      // The plant takes round(period / integrator_dt) RK4 steps per period,
      // an int: 1e-10 would overflow it, 1e-7 take minutes per step.
      if (lower_period / h > kMaxIntegratorSubsteps * (1.0 + 1e-9)) {
        Fail("integrator_dt", "must be at least dt / lower.substeps / " +
                                  FormatCount(kMaxIntegratorSubsteps) + " = " +
                                  FormatNumber(lower_period / kMaxIntegratorSubsteps) +
                                  " (the cap of " + FormatCount(kMaxIntegratorSubsteps) +
                                  " RK4 steps per lower-layer period), got " + FormatNumber(h));
      }
      s->integrator_dt = h;
    } else if (s->integrator_step() > limit) {
      // The default T/20 would step over a lower-layer period when substeps
      // exceed 20; one RK4 step per period is then the natural default.
      s->integrator_dt = lower_period;
    }
  }

  void ParseReference(const json& v, ReferenceConfig* r) const {
    CheckKeys(v, "reference", {"start", "heading", "speed", "path"});
    if (const json* x = Find(v, "start")) r->start = Vector<2>(*x, "reference.start");
    if (const json* x = Find(v, "heading")) r->heading = Number(*x, "reference.heading");
    if (const json* x = Find(v, "speed")) r->speed = NonNegative(*x, "reference.speed");
    if (const json* x = Find(v, "path")) ParsePath(*x, &r->path);
  }

  // reference.path: [{"type": "straight", "length": L} |
  //                  {"type": "arc", "radius": R, "angle": a}, ...]
  void ParsePath(const json& v, std::vector<PathPiece>* pieces) const {
    List(v, "reference.path");
    if (v.size() > static_cast<std::size_t>(kMaxPathPieces)) {
      Fail("reference.path", "at most " + std::to_string(kMaxPathPieces) +
                                 " pieces (the cap on path pieces), got " + std::to_string(v.size()));
    }
    pieces->clear();
    for (std::size_t k = 0; k < v.size(); ++k) {
      const std::string path = Element("reference.path", k);
      const json& item = v[k];
      if (!item.is_object()) Fail(path, "expected an object {\"type\": \"straight\" | \"arc\", ...}");
      const json* type = Find(item, "type");
      if (!type) Fail(Child(path, "type"), "required: \"straight\" or \"arc\"");
      const std::string name = String(*type, Child(path, "type"));
      PathPiece piece;
      if (name == "straight") {
        CheckKeys(item, path, {"type", "length"});
        const json* length = Find(item, "length");
        if (!length) Fail(Child(path, "length"), "required for a straight piece");
        piece.type = PathPieceType::kStraight;
        piece.length = Positive(*length, Child(path, "length"));
      } else if (name == "arc") {
        CheckKeys(item, path, {"type", "radius", "angle"});
        const json* radius = Find(item, "radius");
        const json* angle = Find(item, "angle");
        if (!radius) Fail(Child(path, "radius"), "required for an arc");
        if (!angle) Fail(Child(path, "angle"), "required for an arc (rad, + to the left)");
        piece.type = PathPieceType::kArc;
        piece.radius = Positive(*radius, Child(path, "radius"));
        piece.angle = Number(*angle, Child(path, "angle"));
        if (piece.angle == 0.0 || std::abs(piece.angle) > 8.0 * std::acos(-1.0)) {
          Fail(Child(path, "angle"), "an arc turns by a non-zero angle of at most 8 pi rad, got " +
                                         FormatNumber(piece.angle));
        }
      } else {
        Fail(Child(path, "type"), "unknown path piece \"" + name + "\": \"straight\" or \"arc\"");
      }
      pieces->push_back(piece);
    }
  }

  // A present key whose value is set: not null, nor an object of unset
  // values (the defaults document writes nulls for the generators' keys).
  static bool IsUnset(const json& v) {
    if (v.is_null()) return true;
    if (!v.is_object() || v.empty()) return false;
    return std::all_of(v.begin(), v.end(), [](const json& x) { return IsUnset(x); });
  }
  static const json* FindSet(const json& object, const char* key) {
    const json* x = Find(object, key);
    return x && !IsUnset(*x) ? x : nullptr;
  }

  void ParseFormation(const json& v, Scenario* s) {
    CheckKeys(v, "formation", {"offsets", "shape", "n", "spacing"});
    const json* shape = FindSet(v, "shape");
    const json* n = FindSet(v, "n");
    const json* spacing = FindSet(v, "spacing");
    const json* offsets = Find(v, "offsets");
    if (shape) {
      if (offsets) Fail("formation.offsets", "give either formation.offsets or formation.shape");
      const std::string name = String(*shape, "formation.shape");
      if (!IsFormationShape(name)) {
        Fail("formation.shape", "unknown shape \"" + name + "\" (expected one of " +
                                    FormationShapes() + ")");
      }
      const int count = n ? Integer(*n, "formation.n", 1, kMaxVessels) : 6;
      const double s_m = spacing ? Positive(*spacing, "formation.spacing") : 1.0;
      s->offsets = FormationOffsets(name, count, s_m);
      generated_formation_ = true;
      return;
    }
    if (n || spacing) {
      Fail(n ? "formation.n" : "formation.spacing", "needs formation.shape (the shape to generate)");
    }
    if (!offsets) return;
    const std::string path = "formation.offsets";
    List(*offsets, path);
    if (offsets->empty()) Fail(path, "needs at least one vessel");
    if (offsets->size() > static_cast<std::size_t>(kMaxVessels)) {
      Fail(path, "at most " + std::to_string(kMaxVessels) + " vessels (the cap on vessels), got " +
                     std::to_string(offsets->size()));
    }
    s->offsets.clear();
    for (std::size_t i = 0; i < offsets->size(); ++i) {
      s->offsets.push_back(Vector<2>((*offsets)[i], Element(path, i)));
    }
  }

  void ParseInitial(const json* v, Scenario* s) const {
    const std::size_t n = s->offsets.size();
    const json* poses = nullptr;
    const json* velocities = nullptr;
    const json* near = nullptr;
    if (v) {
      CheckKeys(*v, "initial", {"poses", "velocities", "near_slots"});
      poses = Find(*v, "poses");
      velocities = Find(*v, "velocities");
      near = FindSet(*v, "near_slots");
    }
    if (near || (!poses && generated_formation_)) {
      // Generated: each vessel near its slot at t = 0 (exactly at it by
      // default for a generated formation).
      if (poses) Fail("initial.poses", "give either initial.poses or initial.near_slots");
      double spread = 0.0, heading = 0.0;
      uint64_t seed = 0;
      if (near) {
        CheckKeys(*near, "initial.near_slots", {"spread", "heading", "seed"});
        if (const json* x = FindSet(*near, "spread")) {
          spread = NonNegative(*x, "initial.near_slots.spread");
        }
        if (const json* x = FindSet(*near, "heading")) {
          heading = NonNegative(*x, "initial.near_slots.heading");
        }
        if (const json* x = FindSet(*near, "seed")) {
          if (!x->is_number_unsigned() && !(x->is_number_integer() && x->get<int64_t>() >= 0)) {
            Fail("initial.near_slots.seed", "expected a non-negative integer, got " + Describe(*x));
          }
          seed = x->get<uint64_t>();
        }
      }
      s->initial_poses = PosesNearSlots(s->offsets, s->reference, spread, heading, seed);
    }
    if (poses) {
      const std::string path = "initial.poses";
      List(*poses, path);
      s->initial_poses.clear();
      for (std::size_t i = 0; i < poses->size(); ++i) {
        s->initial_poses.push_back(Vector<3>((*poses)[i], Element(path, i)));
      }
    }
    if (s->initial_poses.size() != n) {
      Fail("initial.poses", "has " + std::to_string(s->initial_poses.size()) + " entries" +
                                (poses ? "" : " (the default)") +
                                ", but formation.offsets defines " + std::to_string(n) +
                                " vessels");
    }
    if (velocities) {
      const std::string path = "initial.velocities";
      if (velocities->is_string()) {
        if (velocities->get<std::string>() != "uniform") {
          Fail(path, "expected \"uniform\" or a list of [u, v, r], got " + Describe(*velocities));
        }
        s->initial_velocities.clear();
      } else {
        if (!velocities->is_array()) {
          Fail(path, "expected \"uniform\" or a list of [u, v, r], got " + Describe(*velocities));
        }
        if (velocities->size() != n) {
          Fail(path, "has " + std::to_string(velocities->size()) +
                         " entries, but formation.offsets defines " + std::to_string(n) +
                         " vessels");
        }
        s->initial_velocities.clear();
        for (std::size_t i = 0; i < n; ++i) {
          s->initial_velocities.push_back(Vector<3>((*velocities)[i], Element(path, i)));
        }
      }
    }
  }

  int VesselId(const json& v, const std::string& path, int first_allowed, int n) const {
    if (!v.is_number()) Fail(path, "expected a vessel id, got " + Describe(v));
    // Range is reported in terms of the formation so that a shrunk formation
    // with a default topology explains itself.
    const int id =
        Integer(v, path, std::numeric_limits<int>::min(), std::numeric_limits<int>::max());
    if (id < first_allowed || id > n) {
      Fail(path, "vessel id " + std::to_string(id) + " is out of range " +
                     std::to_string(first_allowed) + ".." + std::to_string(n) +
                     " (formation.offsets defines " + std::to_string(n) + " vessels)");
    }
    return id;
  }

  void ParseTopology(const json* v, Scenario* s) const {
    const int n = s->num_vessels();
    const json* edges = nullptr;
    const json* backups = nullptr;
    const json* generate = nullptr;
    if (v) {
      CheckKeys(*v, "topology", {"edges", "backups", "generate"});
      edges = Find(*v, "edges");
      backups = Find(*v, "backups");
      generate = FindSet(*v, "generate");
    }
    TopologyConfig& t = s->topology;
    if (generate || (!edges && !backups && generated_formation_)) {
      // Generated: nearest slots ahead (a generated formation without a
      // topology gets 2 senders and 1 backup each).
      if (edges || backups) {
        Fail(edges ? "topology.edges" : "topology.backups",
             "give either topology.edges/backups or topology.generate");
      }
      int senders = 2, spare = 1;
      if (generate) {
        CheckKeys(*generate, "topology.generate", {"senders", "backups"});
        if (const json* x = FindSet(*generate, "senders")) {
          senders = Integer(*x, "topology.generate.senders", 1, kMaxVessels);
        }
        if (const json* x = FindSet(*generate, "backups")) {
          spare = Integer(*x, "topology.generate.backups", 0, kMaxVessels);
        }
      }
      t = NearestAheadTopology(s->offsets, senders, spare);
    }
    if (edges) {
      const std::string path = "topology.edges";
      List(*edges, path);
      t.edges.clear();
      for (std::size_t k = 0; k < edges->size(); ++k) {
        const std::string edge_path = Element(path, k);
        const json& e = (*edges)[k];
        List(e, edge_path);
        if (e.size() != 2) {
          Fail(edge_path,
               "expected [sender, receiver], got " + std::to_string(e.size()) + " entries");
        }
        t.edges.push_back({VesselId(e[0], Element(edge_path, 0), 1, n),
                           VesselId(e[1], Element(edge_path, 1), 1, n)});
      }
    }
    // Defaults are checked too: they name vessels a smaller formation lacks.
    for (std::size_t k = 0; k < t.edges.size(); ++k) {
      const std::string edge_path = Element("topology.edges", k);
      const auto& e = t.edges[k];
      for (int j = 0; j < 2; ++j) {
        if (e[j] < 1 || e[j] > n) {
          Fail(edge_path, "vessel id " + std::to_string(e[j]) + " is out of range 1.." +
                              std::to_string(n) + (edges ? "" : " (the default topology)"));
        }
      }
      if (e[0] == e[1]) Fail(edge_path, "a vessel cannot send to itself");
      for (std::size_t j = 0; j < k; ++j) {
        if (t.edges[j] == e) {
          Fail(edge_path, "duplicates " + Element("topology.edges", j) + " (" +
                              std::to_string(e[0]) + "->" + std::to_string(e[1]) + ")");
        }
      }
    }

    if (backups) {
      const std::string path = "topology.backups";
      if (!backups->is_object()) Fail(path, "expected an object, got " + Describe(*backups));
      t.backups.clear();
      for (const auto& item : backups->items()) {
        const std::string key_path = Child(path, item.key());
        const int receiver = ReceiverKey(item.key(), key_path, n);
        List(item.value(), key_path);
        std::vector<int> senders;
        for (std::size_t i = 0; i < item.value().size(); ++i) {
          senders.push_back(VesselId(item.value()[i], Element(key_path, i), 1, n));
        }
        t.backups[receiver] = senders;
      }
    }
    for (const auto& [receiver, senders] : t.backups) {
      const std::string key_path = "topology.backups." + std::to_string(receiver);
      if (receiver < 2 || receiver > n) {
        Fail(key_path, "receiver id " + std::to_string(receiver) + " is out of range 2.." +
                           std::to_string(n) + (backups ? "" : " (the default topology)"));
      }
      for (std::size_t i = 0; i < senders.size(); ++i) {
        const std::string sender_path = Element(key_path, i);
        const int b = senders[i];
        if (b < 1 || b > n) {
          Fail(sender_path, "vessel id " + std::to_string(b) + " is out of range 1.." +
                                std::to_string(n) + (backups ? "" : " (the default topology)"));
        }
        if (b == receiver) Fail(sender_path, "a vessel cannot be its own backup");
        if (std::find(senders.begin(), senders.begin() + i, b) != senders.begin() + i) {
          Fail(sender_path, "backup sender " + std::to_string(b) + " is listed twice");
        }
        const std::array<int, 2> edge{b, receiver};
        if (std::find(t.edges.begin(), t.edges.end(), edge) != t.edges.end()) {
          Fail(sender_path,
               std::to_string(b) + "->" + std::to_string(receiver) + " is already an active edge");
        }
      }
    }

    const std::string cut_off = FindCutOffVessel(BuildTopology(t, n));
    if (!cut_off.empty()) Fail("topology", cut_off);
  }

  // Backup keys are receiver ids written in plain decimal ("4", not "04").
  int ReceiverKey(const std::string& key, const std::string& path, int n) const {
    const bool decimal =
        !key.empty() && key.size() <= 6 && key[0] != '0' &&
        std::all_of(key.begin(), key.end(), [](char c) { return c >= '0' && c <= '9'; });
    if (!decimal) Fail(path, "a backup key must be a receiver id in decimal, got \"" + key + "\"");
    const int id = std::stoi(key);
    if (id < 2 || id > n) {
      Fail(path, "receiver id " + key + " is out of range 2.." + std::to_string(n) +
                     " (the leader has no backups)");
    }
    return id;
  }

  void ParsePv(const json& v, PvConfig* pv) const {
    CheckKeys(v, "pv",
              {"sigma", "gain", "residual", "detector", "drop_timeout", "cusum", "window"});
    if (const json* x = Find(v, "sigma")) pv->sigma = Positive(*x, "pv.sigma");
    if (const json* x = Find(v, "gain")) pv->gain = NonNegative(*x, "pv.gain");
    if (const json* x = Find(v, "residual")) pv->residual = Enum(*x, "pv.residual", kResiduals);
    if (const json* x = Find(v, "detector")) pv->detector = Enum(*x, "pv.detector", kDetectors);
    if (const json* x = Find(v, "drop_timeout")) {
      pv->drop_timeout = Integer(*x, "pv.drop_timeout", 1, std::numeric_limits<int>::max());
    }
    if (const json* c = Find(v, "cusum")) {
      CheckKeys(*c, "pv.cusum", {"drift", "threshold"});
      if (const json* x = Find(*c, "drift")) pv->cusum.drift = NonNegative(*x, "pv.cusum.drift");
      if (const json* x = Find(*c, "threshold")) {
        pv->cusum.threshold = Positive(*x, "pv.cusum.threshold");
      }
    }
    if (const json* w = Find(v, "window")) {
      CheckKeys(*w, "pv.window", {"length", "threshold"});
      if (const json* x = Find(*w, "length")) {
        pv->window.length = Integer(*x, "pv.window.length", 1, kMaxDetectorWindow);
      }
      if (const json* x = Find(*w, "threshold")) {
        pv->window.threshold = Positive(*x, "pv.window.threshold");
      }
    }
  }

  void ParseDisturbance(const json& v, DisturbanceConfig* d) const {
    CheckKeys(v, "disturbance", {"current", "force", "gust"});
    if (const json* c = Find(v, "current")) {
      CheckKeys(*c, "disturbance.current", {"speed", "direction"});
      if (const json* x = Find(*c, "speed")) {
        d->current.speed = NonNegative(*x, "disturbance.current.speed");
      }
      if (const json* x = Find(*c, "direction")) {
        d->current.direction = Number(*x, "disturbance.current.direction");
      }
    }
    if (const json* f = Find(v, "force")) {
      CheckKeys(*f, "disturbance.force", {"surge", "sway", "yaw"});
      if (const json* x = Find(*f, "surge")) d->force.surge = Number(*x, "disturbance.force.surge");
      if (const json* x = Find(*f, "sway")) d->force.sway = Number(*x, "disturbance.force.sway");
      if (const json* x = Find(*f, "yaw")) d->force.yaw = Number(*x, "disturbance.force.yaw");
    }
    if (const json* g = Find(v, "gust")) {
      CheckKeys(*g, "disturbance.gust", {"std", "tau"});
      if (const json* x = Find(*g, "std")) d->gust.std = NonNegative(*x, "disturbance.gust.std");
      if (const json* x = Find(*g, "tau")) d->gust.tau = Positive(*x, "disturbance.gust.tau");
    }
  }

  void ParseSensing(const json& v, SensingConfig* c) const {
    CheckKeys(v, "sensing", {"pose_std", "pose_bias", "velocity_std", "velocity_bias"});
    if (const json* x = Find(v, "pose_std")) c->pose_std = Weights<3>(*x, "sensing.pose_std");
    if (const json* x = Find(v, "pose_bias")) c->pose_bias = Vector<3>(*x, "sensing.pose_bias");
    if (const json* x = Find(v, "velocity_std")) {
      c->velocity_std = Weights<3>(*x, "sensing.velocity_std");
    }
    if (const json* x = Find(v, "velocity_bias")) {
      c->velocity_bias = Vector<3>(*x, "sensing.velocity_bias");
    }
  }

  double Probability(const json& v, const std::string& path) const {
    const double x = Number(v, path);
    if (!(x >= 0.0 && x <= 1.0)) Fail(path, "a probability in [0, 1], got " + FormatNumber(x));
    return x;
  }

  // `{"fixed": d}` or `{"min": a, "max": b}` (each defaulting to 0), whole
  // steps in [0, kMaxLatency]; a null `fixed` is unset (the defaults
  // document's).
  LatencyConfig ParseLatency(const json& v, const std::string& path) const {
    CheckKeys(v, path, {"fixed", "min", "max"});
    LatencyConfig c;
    if (const json* x = FindSet(v, "fixed")) {
      for (const char* other : {"min", "max"}) {
        if (Find(v, other)) {
          Fail(Child(path, other), std::string("exclusive with ") + Child(path, "fixed") +
                                       " (fixed d is min = max = d)");
        }
      }
      c.min = c.max = Integer(*x, Child(path, "fixed"), 0, kMaxLatency);
      return c;
    }
    if (const json* x = Find(v, "min")) c.min = Integer(*x, Child(path, "min"), 0, kMaxLatency);
    if (const json* x = Find(v, "max")) c.max = Integer(*x, Child(path, "max"), 0, kMaxLatency);
    if (c.max < c.min) {
      Fail(Child(path, "max"), "must be at least " + Child(path, "min") + " = " +
                                   std::to_string(c.min) + ", got " + std::to_string(c.max));
    }
    return c;
  }

  BurstConfig ParseBurst(const json& v, const std::string& path) const {
    CheckKeys(v, path, {"p", "r", "loss_good", "loss_bad"});
    BurstConfig c;
    if (const json* x = Find(v, "p")) c.p = Probability(*x, Child(path, "p"));
    if (const json* x = Find(v, "r")) c.r = Probability(*x, Child(path, "r"));
    if (const json* x = Find(v, "loss_good")) c.loss_good = Probability(*x, Child(path, "loss_good"));
    if (const json* x = Find(v, "loss_bad")) c.loss_bad = Probability(*x, Child(path, "loss_bad"));
    return c;
  }

  void ParseNetwork(const json& v, Scenario* s) const {
    CheckKeys(v, "network", {"loss", "latency", "burst", "out_of_order", "links"});
    NetworkConfig& c = s->network;
    if (const json* x = Find(v, "loss")) c.loss = Probability(*x, "network.loss");
    if (const json* x = Find(v, "out_of_order")) {
      c.out_of_order = Enum(*x, "network.out_of_order", kOutOfOrder);
    }
    if (const json* x = Find(v, "latency")) c.latency = ParseLatency(*x, "network.latency");
    if (const json* x = Find(v, "burst")) c.burst = ParseBurst(*x, "network.burst");
    if (const json* x = Find(v, "links")) {
      List(*x, "network.links");
      const Topology topology = BuildTopology(s->topology, s->num_vessels());
      c.links.clear();
      for (std::size_t k = 0; k < x->size(); ++k) {
        const std::string path = Element("network.links", k);
        const json& e = (*x)[k];
        CheckKeys(e, path, {"link", "loss", "latency", "burst"});
        LinkNetworkConfig l;
        const json* link = Find(e, "link");
        if (!link) Fail(Child(path, "link"), "required");
        l.link = Link(*link, Child(path, "link"), topology);
        for (const LinkNetworkConfig& before : c.links) {
          if (before.link == l.link) {
            Fail(Child(path, "link"), "link " + std::to_string(l.link[0]) + "->" +
                                          std::to_string(l.link[1]) + " is listed twice");
          }
        }
        const json* loss = Find(e, "loss");
        const json* latency = Find(e, "latency");
        const json* burst = Find(e, "burst");
        if (!loss && !latency && !burst) {
          Fail(Child(path, "loss"), "required: a link entry sets at least one of loss, latency, "
                                    "burst");
        }
        if (loss) l.loss = Probability(*loss, Child(path, "loss"));
        if (latency) l.latency = ParseLatency(*latency, Child(path, "latency"));
        if (burst) l.burst = ParseBurst(*burst, Child(path, "burst"));
        c.links.push_back(l);
      }
    }
  }

  void ParseFaults(const json& v, Scenario* s) const {
    List(v, "faults");
    if (v.size() > static_cast<std::size_t>(kMaxFaults)) {
      Fail("faults", "at most " + std::to_string(kMaxFaults) + " faults (the cap on faults), got " +
                         std::to_string(v.size()));
    }
    const int n = s->num_vessels();
    const Topology topology = BuildTopology(s->topology, n);
    s->faults.clear();
    for (std::size_t k = 0; k < v.size(); ++k) {
      const std::string path = Element("faults", k);
      const json& f = v[k];
      CheckKeys(f, path, {"type", "link", "agent", "start", "end", "magnitude", "direction"});
      FaultConfig fault;
      const json* type = Find(f, "type");
      if (!type) Fail(Child(path, "type"), "required");
      fault.type = Enum(*type, Child(path, "type"), kFaultTypes);
      const std::string type_name = ToString(fault.type);
      const json* link = Find(f, "link");
      const json* agent = Find(f, "agent");
      if (IsLinkFault(fault.type)) {
        if (agent)
          Fail(Child(path, "agent"), "a " + type_name + " fault targets a link, not an agent");
        if (!link) Fail(Child(path, "link"), "required for a " + type_name + " fault");
        fault.link = Link(*link, Child(path, "link"), topology);
      } else {
        if (link)
          Fail(Child(path, "link"), "a " + type_name + " fault targets an agent, not a link");
        if (!agent) Fail(Child(path, "agent"), "required for a " + type_name + " fault");
        fault.agent = VesselId(*agent, Child(path, "agent"), 1, n);
      }
      const json* start = Find(f, "start");
      if (!start) Fail(Child(path, "start"), "required");
      fault.start = Integer(*start, Child(path, "start"), 0, std::numeric_limits<int>::max() - 1);
      const json* end = Find(f, "end");
      if (!end) Fail(Child(path, "end"), "required");
      fault.end = Integer(*end, Child(path, "end"), std::numeric_limits<int>::min(),
                          std::numeric_limits<int>::max());
      if (fault.end <= fault.start) {
        Fail(Child(path, "end"), "must be after start (" + std::to_string(fault.start) +
                                     "): the window is [start, end), got " +
                                     std::to_string(fault.end));
      }
      const json* magnitude = Find(f, "magnitude");
      if (!magnitude) Fail(Child(path, "magnitude"), "required");
      fault.magnitude = NonNegative(*magnitude, Child(path, "magnitude"));
      if (fault.type == FaultType::kActuator && fault.magnitude > 1.0) {
        Fail(Child(path, "magnitude"),
             "an actuator fault scales inputs by 1 - magnitude, so it must be <= 1, got " +
                 FormatNumber(fault.magnitude));
      }
      if (const json* x = Find(f, "direction"))
        fault.direction = Number(*x, Child(path, "direction"));
      s->faults.push_back(fault);
    }
  }

  std::array<int, 2> Link(const json& v, const std::string& path, const Topology& topology) const {
    List(v, path);
    if (v.size() != 2) {
      Fail(path, "expected [sender, receiver], got " + std::to_string(v.size()) + " entries");
    }
    const int lo = std::numeric_limits<int>::min(), hi = std::numeric_limits<int>::max();
    const std::array<int, 2> link{Integer(v[0], Element(path, 0), lo, hi),
                                  Integer(v[1], Element(path, 1), lo, hi)};
    if (!topology.HasLink(link[0] - 1, link[1] - 1)) {
      Fail(path, "no link " + std::to_string(link[0]) + "->" + std::to_string(link[1]) +
                     " in the topology (neither an active edge nor a backup)");
    }
    return link;
  }

  std::string Preset(const json& v, const std::string& path) const {
    std::string name = String(v, path);
    if (!IsKnownVesselPreset(name)) {
      Fail(path, "unknown vessel preset \"" + name + "\" (expected \"paper\" or \"cybership2\")");
    }
    return name;
  }

  // A relative error: the model's value times 1 + error, which must stay
  // positive.
  void RelativeError(const json& v, const std::string& section, const char* key,
                     double* out) const {
    if (const json* x = Find(v, key)) {
      const std::string path = Child(section, key);
      *out = Number(*x, path);
      if (!(*out > -1.0 && *out <= 10.0)) {
        Fail(path, "a relative error in (-1, 10], got " + FormatNumber(*out));
      }
    }
  }

  // `controller`, or a class's `vessels[k].controller` (whose omitted keys
  // keep what *c holds: the fleet-wide values).
  void ParseController(const json& v, const std::string& section, ControllerConfig* c) const {
    CheckKeys(v, section, {"vessel", "mass", "inertia", "damping"});
    if (const json* x = Find(v, "vessel")) {
      if (x->is_null()) {
        c->vessel.reset();
      } else {
        c->vessel = Preset(*x, Child(section, "vessel"));
      }
    }
    RelativeError(v, section, "mass", &c->mass_error);
    RelativeError(v, section, "inertia", &c->inertia_error);
    RelativeError(v, section, "damping", &c->damping_error);
  }

  // `vessels[k].ids`: a list of ids, or {from, to, step} (defaults 1, the
  // last vessel, 1). Ascending, without repeats.
  std::vector<int> VesselIds(const json& v, const std::string& path, int n) const {
    std::vector<int> ids;
    if (v.is_object()) {
      CheckKeys(v, path, {"from", "to", "step"});
      const json* from = Find(v, "from");
      const json* to = Find(v, "to");
      const json* step = Find(v, "step");
      const int first = from ? Integer(*from, Child(path, "from"), 1, n) : 1;
      const int last = to ? Integer(*to, Child(path, "to"), first, n) : n;
      const int by = step ? Integer(*step, Child(path, "step"), 1, kMaxVessels) : 1;
      for (int id = first; id <= last; id += by) ids.push_back(id);
      return ids;
    }
    if (!v.is_array()) {
      Fail(path, "expected a list of vessel ids or {\"from\", \"to\", \"step\"}, got " +
                     Describe(v));
    }
    if (v.empty()) Fail(path, "needs at least one vessel id");
    for (std::size_t k = 0; k < v.size(); ++k) {
      const int id = Integer(v[k], Element(path, k), 1, n);
      if (std::find(ids.begin(), ids.end(), id) != ids.end()) {
        Fail(Element(path, k), "vessel " + std::to_string(id) + " is listed twice");
      }
      ids.push_back(id);
    }
    std::sort(ids.begin(), ids.end());
    return ids;
  }

  // `vessels`: the classes of a mixed fleet. Every key a class omits keeps
  // the fleet-wide value, except the bounds of a class whose preset is not
  // the fleet's: they default to that preset's own.
  void ParseVessels(const json& v, bool unit_set, Scenario* s) const {
    List(v, "vessels");
    const int n = s->num_vessels();
    std::vector<int> owner(static_cast<std::size_t>(n), -1);
    s->vessel_classes.clear();
    for (std::size_t k = 0; k < v.size(); ++k) {
      const std::string path = Element("vessels", k);
      const json& e = v[k];
      CheckKeys(e, path, {"ids", "vessel", "hull", "controller", "upper", "lower"});
      VesselClassConfig c;
      const json* ids = Find(e, "ids");
      if (!ids) Fail(Child(path, "ids"), "required: the vessels of this class");
      c.ids = VesselIds(*ids, Child(path, "ids"), n);
      for (int id : c.ids) {
        int& o = owner[static_cast<std::size_t>(id - 1)];
        if (o >= 0) {
          Fail(Child(path, "ids"), "vessel " + std::to_string(id) + " is already in " +
                                       Element("vessels", static_cast<std::size_t>(o)));
        }
        o = static_cast<int>(k);
      }
      c.vessel = s->vessel;
      if (const json* x = Find(e, "vessel")) c.vessel = Preset(*x, Child(path, "vessel"));
      const VesselModel preset = MakeVesselModel(c.vessel);
      if (!unit_set && preset.length_unit != s->length_unit) {
        Fail(Child(path, "vessel"),
             "the preset \"" + c.vessel + "\" measures lengths in " + preset.length_unit +
                 " and the fleet's (\"" + s->vessel + "\") in " + s->length_unit +
                 ": set length_unit to the unit the scenario's numbers are in");
      }
      if (const json* x = Find(e, "hull")) {
        const std::string hull = Child(path, "hull");
        CheckKeys(*x, hull, {"mass", "inertia", "damping"});
        RelativeError(*x, hull, "mass", &c.hull.mass_error);
        RelativeError(*x, hull, "inertia", &c.hull.inertia_error);
        RelativeError(*x, hull, "damping", &c.hull.damping_error);
      }
      c.controller = s->controller;
      if (const json* x = Find(e, "controller")) {
        ParseController(*x, Child(path, "controller"), &c.controller);
      }
      const bool own = c.vessel != s->vessel;
      for (int i = 0; i < 3; ++i) {
        c.upper_input_min[i] = own ? preset.velocity_min[i] : s->upper.input_min[i];
        c.upper_input_max[i] = own ? preset.velocity_max[i] : s->upper.input_max[i];
      }
      for (int i = 0; i < 2; ++i) {
        c.lower_input_min[i] = own ? preset.tau_min[i] : s->lower.input_min[i];
        c.lower_input_max[i] = own ? preset.tau_max[i] : s->lower.input_max[i];
      }
      if (const json* x = Find(e, "upper")) {
        ParseClassBounds(*x, Child(path, "upper"), &c.upper_input_min, &c.upper_input_max);
      }
      if (const json* x = Find(e, "lower")) {
        ParseClassBounds(*x, Child(path, "lower"), &c.lower_input_min, &c.lower_input_max);
      }
      s->vessel_classes.push_back(std::move(c));
    }
  }

  // A class's `upper` or `lower`: its input bounds alone.
  template <std::size_t K>
  void ParseClassBounds(const json& v, const std::string& section, std::array<double, K>* lo,
                        std::array<double, K>* hi) const {
    CheckKeys(v, section, {"input_min", "input_max"});
    if (const json* b = Find(v, "input_min")) *lo = Vector<K>(*b, Child(section, "input_min"));
    if (const json* b = Find(v, "input_max")) *hi = Vector<K>(*b, Child(section, "input_max"));
    CheckBounds(*lo, *hi, section);
  }

  void ParseSuccess(const json& v, SuccessConfig* c) const {
    CheckKeys(v, "success",
              {"tolerance", "hold", "settle_within", "recover_within", "diverged",
               "safety_distance", "fail_on_collision"});
    const int int_max = std::numeric_limits<int>::max();
    if (const json* x = Find(v, "tolerance")) c->tolerance = Positive(*x, "success.tolerance");
    if (const json* x = Find(v, "hold")) c->hold = Integer(*x, "success.hold", 1, int_max);
    if (const json* x = Find(v, "settle_within")) {
      c->settle_within = Integer(*x, "success.settle_within", 0, int_max);
    }
    if (const json* x = Find(v, "recover_within")) {
      c->recover_within = Integer(*x, "success.recover_within", 0, int_max);
    }
    if (const json* x = Find(v, "diverged")) c->diverged = Number(*x, "success.diverged");
    if (!(c->diverged > c->tolerance)) {
      Fail("success.diverged", "must exceed success.tolerance = " + FormatNumber(c->tolerance) +
                                   ", got " + FormatNumber(c->diverged));
    }
    if (const json* x = Find(v, "safety_distance")) {
      c->safety_distance = NonNegative(*x, "success.safety_distance");
    }
    if (const json* x = Find(v, "fail_on_collision")) {
      c->fail_on_collision = Boolean(*x, "success.fail_on_collision");
    }
  }

  // The bounds on a whole trial (scenario_io.h): the plant's RK4 steps and
  // the layer solves' work, each computed in floating point so that nothing
  // overflows on the way.
  // The reference lower solver predicts one RK4 step per lower period; a
  // controller model that needs shorter steps (CyberShip II: 0.25 s) cannot
  // use it at this period.
  void CheckLowerSolver(const Scenario& s) const {
    if (s.HasFleetWideVessels()) CheckLowerSolverFor(s, s.controller.vessel.value_or(s.vessel), "");
    for (std::size_t k = 0; k < s.vessel_classes.size(); ++k) {
      const VesselClassConfig& c = s.vessel_classes[k];
      CheckLowerSolverFor(s, c.controller.vessel.value_or(c.vessel),
                          " (the controller of " + Element("vessels", k) + ")");
    }
  }

  void CheckLowerSolverFor(const Scenario& s, const std::string& vessel,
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

  void CheckTrialWork(const Scenario& s) const {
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

  const std::string& source_;
  bool generated_formation_ = false;
};

// ---------------------------------------------------------------------------
// Paths into the scenario schema.

struct PathSegment {
  bool is_index = false;
  std::string key;
  std::size_t index = 0;
};

// Parses "a.b[2][0].c". Returns false with *why on a syntax error.
bool ParsePath(const std::string& path, std::vector<PathSegment>* segments, std::string* why) {
  segments->clear();
  std::size_t i = 0;
  const std::size_t n = path.size();
  if (n == 0) {
    *why = "empty path";
    return false;
  }
  bool expect_key = true;  // the path starts with a key
  while (i < n) {
    if (path[i] == '[') {
      const std::size_t close = path.find(']', i);
      if (close == std::string::npos) {
        *why = "unclosed '['";
        return false;
      }
      const std::string digits = path.substr(i + 1, close - i - 1);
      if (digits.empty() || digits.size() > 9 ||
          !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) {
        *why = "a list index must be a non-negative integer, got [" + digits + "]";
        return false;
      }
      if (segments->empty()) {
        *why = "a path starts with a key";
        return false;
      }
      PathSegment segment;
      segment.is_index = true;
      segment.index = static_cast<std::size_t>(std::stoul(digits));
      segments->push_back(segment);
      i = close + 1;
      expect_key = false;
      continue;
    }
    if (path[i] == '.') {
      if (segments->empty() || expect_key) {
        *why = "empty key";
        return false;
      }
      ++i;
      expect_key = true;
      if (i == n) {
        *why = "empty key";
        return false;
      }
      continue;
    }
    if (!expect_key) {
      *why = "expected '.' or '[' after a list index";
      return false;
    }
    std::size_t end = i;
    while (end < n && path[end] != '.' && path[end] != '[' && path[end] != ']') ++end;
    if (end == i) {
      *why = "unexpected ']'";
      return false;
    }
    PathSegment segment;
    segment.key = path.substr(i, end - i);
    segments->push_back(segment);
    i = end;
    expect_key = false;
  }
  return true;
}

// Markers in the path schema: {"$list": element} is a list of any length,
// {"$map": value} an object with vessel-id keys. Neither can clash with a
// scenario key.
constexpr const char* kListMarker = "$list";
constexpr const char* kMapMarker = "$map";

// The defaults document with its variable-length parts replaced by markers.
const json& PathSchema() {
  static const json schema = [] {
    json s = ScenarioDefaults();
    const auto list_of = [](json element) { return json{{kListMarker, std::move(element)}}; };
    s["formation"]["offsets"] = list_of(json::array({0.0, 0.0}));
    s["initial"]["poses"] = list_of(json::array({0.0, 0.0, 0.0}));
    s["initial"]["velocities"] = list_of(json::array({0.0, 0.0, 0.0}));
    s["topology"]["edges"] = list_of(json::array({0, 0}));
    s["topology"]["backups"] = json{{kMapMarker, list_of(0)}};
    const json latency = {{"fixed", nullptr}, {"min", 0}, {"max", 0}};
    const json burst = {{"p", 0.0}, {"r", 1.0}, {"loss_good", 0.0}, {"loss_bad", 1.0}};
    s["network"]["links"] = list_of(json{{"link", json::array({0, 0})},
                                         {"loss", 0.0},
                                         {"latency", latency},
                                         {"burst", burst}});
    const json errors = {{"mass", 0.0}, {"inertia", 0.0}, {"damping", 0.0}};
    json controller = errors;
    controller["vessel"] = nullptr;
    s["vessels"] = list_of(
        json{{"ids", list_of(0)},
             {"vessel", "paper"},
             {"hull", errors},
             {"controller", controller},
             {"upper", {{"input_min", json::array({0.0, 0.0, 0.0})},
                        {"input_max", json::array({0.0, 0.0, 0.0})}}},
             {"lower", {{"input_min", json::array({0.0, 0.0})},
                        {"input_max", json::array({0.0, 0.0})}}}});
    s["reference"]["path"] =
        list_of(json{{"type", "straight"}, {"length", 0.0}, {"radius", 0.0}, {"angle", 0.0}});
    s["faults"] = list_of(json{{"type", "bias"},
                               {"link", json::array({0, 0})},
                               {"agent", 0},
                               {"start", 0},
                               {"end", 0},
                               {"magnitude", 0.0},
                               {"direction", 0.0}});
    return s;
  }();
  return schema;
}

bool IsVesselIdKey(const std::string& key) {
  if (key.empty() || key.size() > 2 || key[0] == '0') return false;
  if (!std::all_of(key.begin(), key.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    return false;
  }
  return std::stoi(key) <= kMaxVessels;
}

bool CheckPath(const std::string& path, std::vector<PathSegment>* segments, std::string* why) {
  if (!ParsePath(path, segments, why)) return false;
  const json* node = &PathSchema();
  std::string prefix;
  for (const PathSegment& segment : *segments) {
    const std::string here =
        segment.is_index ? Element(prefix, segment.index) : Child(prefix, segment.key);
    if (node->is_object() && node->contains(kListMarker)) {
      if (!segment.is_index) {
        *why = prefix + " is a list: expected an index, got ." + segment.key;
        return false;
      }
      if (segment.index > kMaxPathIndex) {
        *why = "index " + std::to_string(segment.index) + " of " + prefix + " is too large";
        return false;
      }
      node = &(*node)[kListMarker];
    } else if (node->is_object() && node->contains(kMapMarker)) {
      if (segment.is_index || !IsVesselIdKey(segment.key)) {
        *why = prefix + " is keyed by receiver id (e.g. " + prefix + ".4)";
        return false;
      }
      node = &(*node)[kMapMarker];
    } else if (node->is_object()) {
      if (segment.is_index) {
        *why = (prefix.empty() ? std::string("the scenario") : prefix) + " is not a list";
        return false;
      }
      const auto it = node->find(segment.key);
      if (it == node->end()) {
        *why = "no key \"" + segment.key + "\" in " +
               (prefix.empty() ? std::string("the scenario") : prefix);
        return false;
      }
      node = &*it;
    } else if (node->is_array()) {
      if (!segment.is_index) {
        *why = prefix + " is a list: expected an index, got ." + segment.key;
        return false;
      }
      if (segment.index >= node->size()) {
        *why = prefix + " has " + std::to_string(node->size()) + " entries";
        return false;
      }
      node = &(*node)[segment.index];
    } else {
      *why = prefix + " is a single value";
      return false;
    }
    prefix = here;
  }
  return true;
}

// upper/lower input bounds default to the document's vessel preset's.
bool IsPresetBound(const std::string& path) {
  return path == "upper.input_min" || path == "upper.input_max" || path == "lower.input_min" ||
         path == "lower.input_max";
}

json PresetBound(const json& doc, const std::string& path) {
  std::string preset = "paper";
  if (doc.is_object() && doc.contains("vessel") && doc["vessel"].is_string() &&
      IsKnownVesselPreset(doc["vessel"].get<std::string>())) {
    preset = doc["vessel"].get<std::string>();
  }
  const VesselModel v = MakeVesselModel(preset);
  const auto list = [](const auto& e) {
    json out = json::array();
    for (int i = 0; i < e.size(); ++i) out.push_back(e[i]);
    return out;
  };
  if (path == "upper.input_min") return list(v.velocity_min);
  if (path == "upper.input_max") return list(v.velocity_max);
  if (path == "lower.input_min") return list(v.tau_min);
  return list(v.tau_max);
}

// vessels[k].upper/lower.input_min/max: the class's bounds as loading
// resolves them (its preset's own when it is not the fleet's, else the
// fleet-wide ones). Returns null when `path` is no such bound.
json ClassBound(const json& doc, const std::string& path) {
  static const std::regex pattern(R"(vessels\[(\d+)\]\.((upper|lower)\.input_(min|max)))");
  std::smatch m;
  if (!std::regex_match(path, m, pattern)) return nullptr;
  const std::string fleet_bound = m[2];
  std::string fleet = "paper";
  if (doc.contains("vessel") && doc["vessel"].is_string()) fleet = doc["vessel"].get<std::string>();
  std::string own = fleet;
  const std::size_t k = std::stoul(m[1]);
  if (doc.contains("vessels") && doc["vessels"].is_array() && k < doc["vessels"].size()) {
    const json& c = doc["vessels"][k];
    if (c.is_object() && c.contains("vessel") && c["vessel"].is_string()) {
      own = c["vessel"].get<std::string>();
    }
  }
  if (own == fleet) {
    // The fleet-wide bound: the file's if it sets one, else the preset's.
    const std::string section = m[3];
    const std::string key = "input_" + std::string(m[4]);
    if (doc.contains(section) && doc[section].is_object() && doc[section].contains(key) &&
        doc[section][key].is_array()) {
      return doc[section][key];
    }
  }
  if (!IsKnownVesselPreset(own)) return nullptr;
  return PresetBound(json{{"vessel", own}}, fleet_bound);
}

// `initial.velocities` is "uniform" by default; writing one component needs
// the explicit list that "uniform" stands for.
json UniformVelocities(const json& doc) {
  std::size_t n = ScenarioDefaults()["formation"]["offsets"].size();
  double speed = ScenarioDefaults()["reference"]["speed"].get<double>();
  if (doc.is_object()) {
    const auto formation = doc.find("formation");
    if (formation != doc.end() && formation->is_object()) {
      const auto offsets = formation->find("offsets");
      if (offsets != formation->end() && offsets->is_array()) n = offsets->size();
    }
    const auto reference = doc.find("reference");
    if (reference != doc.end() && reference->is_object()) {
      const auto v = reference->find("speed");
      if (v != reference->end() && v->is_number()) speed = v->get<double>();
    }
  }
  json list = json::array();
  for (std::size_t i = 0; i < n; ++i) list.push_back(json::array({speed, 0.0, 0.0}));
  return list;
}

}  // namespace

const json& ScenarioDefaults() {
  static const json defaults = [] {
    json d = ScenarioToJson(Scenario{});
    // Derived values stay null so that they follow dt and the upper horizon.
    d["integrator_dt"] = nullptr;
    d["lower"]["np"] = nullptr;
    d["lower"]["input_reference"] = nullptr;  // the vessel preset's
    d["length_unit"] = nullptr;               // the vessel preset's
    // The generators' keys (resolved documents list the offsets, edges and
    // poses they made instead).
    d["formation"]["shape"] = nullptr;
    d["formation"]["n"] = nullptr;
    d["formation"]["spacing"] = nullptr;
    d["topology"]["generate"] = {{"senders", nullptr}, {"backups", nullptr}};
    d["initial"]["near_slots"] = {{"spread", nullptr}, {"heading", nullptr}, {"seed", nullptr}};
    d["lower"]["nc"] = nullptr;
    // Written by ScenarioToJson only when set; `fixed` is min = max.
    d["network"]["latency"] = {{"fixed", nullptr}, {"min", 0}, {"max", 0}};
    d["network"]["burst"] = {{"p", 0.0}, {"r", 1.0}, {"loss_good", 0.0}, {"loss_bad", 1.0}};
    d["network"]["out_of_order"] = ToString(OutOfOrder::kDiscard);
    d["vessels"] = json::array();  // written only when a class is given
    return d;
  }();
  return defaults;
}

Scenario ScenarioFromJson(const json& doc, const std::string& source) {
  return ScenarioParser(source).Parse(doc);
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

namespace {

// lower.input_reference as a resolved document states it: the file's
// reading, else the one of the controller model's preset (SPEC §10). When
// the classes of a mixed fleet have controller presets of different default
// readings it stays null (unset), so that each class takes its own again
// when the document is read back.
json ResolvedInputReference(const Scenario& s) {
  if (s.lower.input_reference) return ToString(*s.lower.input_reference);
  const auto reading = [](const ControllerConfig& c, const std::string& vessel) {
    return MakeVesselModel(c.vessel.value_or(vessel)).input_reference;
  };
  const InputReference fleet = reading(s.controller, s.vessel);
  for (const VesselClassConfig& c : s.vessel_classes) {
    if (reading(c.controller, c.vessel) != fleet) return nullptr;
  }
  return ToString(fleet);
}

}  // namespace

json ScenarioToJson(const Scenario& s) {
  const auto list2 = [](const std::vector<std::array<double, 2>>& v) {
    json out = json::array();
    for (const auto& e : v) out.push_back(e);
    return out;
  };
  const auto list3 = [](const std::vector<std::array<double, 3>>& v) {
    json out = json::array();
    for (const auto& e : v) out.push_back(e);
    return out;
  };

  json doc;
  doc["name"] = s.name;
  doc["steps"] = s.steps;
  doc["dt"] = s.dt;
  doc["plant"] = ToString(s.plant);
  doc["vessel"] = s.vessel;
  doc["length_unit"] = s.length_unit;
  doc["integrator_dt"] = s.integrator_step();
  doc["algorithm"] = ToString(s.algorithm);
  doc["horizon"] = {{"np", s.horizon.np}, {"nc", s.horizon.nc}};
  doc["upper"] = {{"Q", s.upper.Q},
                  {"R", s.upper.R},
                  {"F", s.upper.F},
                  {"G", s.upper.G},
                  {"terminal", s.upper.terminal},
                  {"rate", s.upper.rate},
                  {"input_min", s.upper.input_min},
                  {"input_max", s.upper.input_max},
                  {"kinematics", ToString(s.upper.kinematics)},
                  {"solver", ToString(s.upper.solver)}};
  doc["lower"] = {{"Q", s.lower.Q},
                  {"R", s.lower.R},
                  {"input_min", s.lower.input_min},
                  {"input_max", s.lower.input_max},
                  {"substeps", s.lower.substeps},
                  {"reference", ToString(s.lower.reference)},
                  // Resolved: the preset's reading unless the scenario sets one.
                  {"input_reference", ResolvedInputReference(s)},
                  {"np", s.lower_np()},
                  {"nc", s.lower_nc()},
                  {"solver", ToString(s.lower.solver)}};
  json path = json::array();
  for (const PathPiece& piece : s.reference.path) {
    if (piece.type == PathPieceType::kStraight) {
      path.push_back({{"type", "straight"}, {"length", piece.length}});
    } else {
      path.push_back({{"type", "arc"}, {"radius", piece.radius}, {"angle", piece.angle}});
    }
  }
  doc["reference"] = {{"start", s.reference.start},
                      {"heading", s.reference.heading},
                      {"speed", s.reference.speed},
                      {"path", path}};
  doc["formation"] = {{"offsets", list2(s.offsets)}};
  doc["initial"] = {{"poses", list3(s.initial_poses)}};
  if (s.initial_velocities.empty()) {
    doc["initial"]["velocities"] = "uniform";
  } else {
    doc["initial"]["velocities"] = list3(s.initial_velocities);
  }
  json edges = json::array();
  for (const auto& e : s.topology.edges) edges.push_back(e);
  json backups = json::object();
  for (const auto& [receiver, senders] : s.topology.backups) {
    backups[std::to_string(receiver)] = senders;
  }
  doc["topology"] = {{"edges", edges}, {"backups", backups}};
  doc["pv"] = {{"sigma", s.pv.sigma},
               {"gain", s.pv.gain},
               {"residual", ToString(s.pv.residual)},
               {"detector", ToString(s.pv.detector)},
               {"drop_timeout", s.pv.drop_timeout},
               {"cusum", {{"drift", s.pv.cusum.drift}, {"threshold", s.pv.cusum.threshold}}},
               {"window", {{"length", s.pv.window.length}, {"threshold", s.pv.window.threshold}}}};
  const DisturbanceConfig& d = s.disturbance;
  doc["disturbance"] = {
      {"current", {{"speed", d.current.speed}, {"direction", d.current.direction}}},
      {"force", {{"surge", d.force.surge}, {"sway", d.force.sway}, {"yaw", d.force.yaw}}},
      {"gust", {{"std", d.gust.std}, {"tau", d.gust.tau}}}};
  doc["sensing"] = {{"pose_std", s.sensing.pose_std},
                    {"pose_bias", s.sensing.pose_bias},
                    {"velocity_std", s.sensing.velocity_std},
                    {"velocity_bias", s.sensing.velocity_bias}};
  // Latency and bursts are written only where they are set to something
  // other than their defaults, so that a document without them reads as it
  // did before they existed.
  const auto latency_json = [](const LatencyConfig& l) {
    return json{{"min", l.min}, {"max", l.max}};
  };
  const auto burst_json = [](const BurstConfig& b) {
    return json{{"p", b.p}, {"r", b.r}, {"loss_good", b.loss_good}, {"loss_bad", b.loss_bad}};
  };
  json network_links = json::array();
  for (const LinkNetworkConfig& l : s.network.links) {
    json entry = {{"link", l.link}};
    if (l.loss) entry["loss"] = *l.loss;
    if (l.latency) entry["latency"] = latency_json(*l.latency);
    if (l.burst) entry["burst"] = burst_json(*l.burst);
    network_links.push_back(entry);
  }
  doc["network"] = {{"loss", s.network.loss}, {"links", network_links}};
  if (!(s.network.latency == LatencyConfig{})) {
    doc["network"]["latency"] = latency_json(s.network.latency);
  }
  if (!(s.network.burst == BurstConfig{})) doc["network"]["burst"] = burst_json(s.network.burst);
  if (s.network.out_of_order != OutOfOrder::kDiscard) {
    doc["network"]["out_of_order"] = ToString(s.network.out_of_order);
  }
  json faults = json::array();
  for (const FaultConfig& f : s.faults) {
    json fault = {{"type", ToString(f.type)},
                  {"start", f.start},
                  {"end", f.end},
                  {"magnitude", f.magnitude},
                  {"direction", f.direction}};
    if (IsLinkFault(f.type)) {
      fault["link"] = f.link;
    } else {
      fault["agent"] = f.agent;
    }
    faults.push_back(fault);
  }
  doc["faults"] = faults;
  doc["controller"] = {{"vessel", s.controller.vessel ? json(*s.controller.vessel) : json(nullptr)},
                       {"mass", s.controller.mass_error},
                       {"inertia", s.controller.inertia_error},
                       {"damping", s.controller.damping_error}};
  if (!s.vessel_classes.empty()) {
    json classes = json::array();
    for (const VesselClassConfig& c : s.vessel_classes) {
      classes.push_back(
          {{"ids", c.ids},
           {"vessel", c.vessel},
           {"hull",
            {{"mass", c.hull.mass_error},
             {"inertia", c.hull.inertia_error},
             {"damping", c.hull.damping_error}}},
           {"controller",
            {{"vessel", c.controller.vessel ? json(*c.controller.vessel) : json(nullptr)},
             {"mass", c.controller.mass_error},
             {"inertia", c.controller.inertia_error},
             {"damping", c.controller.damping_error}}},
           {"upper", {{"input_min", c.upper_input_min}, {"input_max", c.upper_input_max}}},
           {"lower", {{"input_min", c.lower_input_min}, {"input_max", c.lower_input_max}}}});
    }
    doc["vessels"] = classes;
  }
  doc["success"] = {{"tolerance", s.success.tolerance},
                    {"hold", s.success.hold},
                    {"settle_within", s.success.settle_within},
                    {"recover_within", s.success.recover_within},
                    {"diverged", s.success.diverged},
                    {"safety_distance", s.success.safety_distance},
                    {"fail_on_collision", s.success.fail_on_collision}};
  return doc;
}

bool IsValidScenarioPath(const std::string& path, std::string* why) {
  std::vector<PathSegment> segments;
  std::string reason;
  const bool ok = CheckPath(path, &segments, &reason);
  if (!ok && why) *why = reason;
  return ok;
}

void SetScenarioPath(json* doc,
                     const std::string& path,
                     const json& value,
                     const std::string& source) {
  std::vector<PathSegment> segments;
  std::string why;
  if (!CheckPath(path, &segments, &why)) {
    throw InputError(source, path, "unknown scenario path (" + why + ")");
  }
  if (!doc->is_null() && !doc->is_object()) {
    throw InputError(source, "", "the scenario is not a JSON object");
  }
  // Edit a copy so that a failure half-way leaves *doc as it was.
  json result = doc->is_null() ? json::object() : *doc;
  json* node = &result;
  // The defaults at the same location, while the path stays inside them.
  const json* defaults = &ScenarioDefaults();
  std::string prefix;
  for (std::size_t i = 0; i < segments.size(); ++i) {
    const PathSegment& segment = segments[i];
    if (segment.is_index) {
      if (!node->is_array()) {
        // A mixed-fleet class's bound starts from the class's own (null: no such bound).
        const json class_bound = node->is_null() ? ClassBound(result, prefix) : json();
        if (prefix == "initial.velocities" &&
            (node->is_null() || (node->is_string() && node->get<std::string>() == "uniform"))) {
          *node = UniformVelocities(result);
        } else if (node->is_null() && IsPresetBound(prefix)) {
          // The bounds default to the vessel preset's, not the paper's.
          *node = PresetBound(result, prefix);
        } else if (!class_bound.is_null()) {
          *node = class_bound;
        } else if (!node->is_null()) {
          throw InputError(source, prefix, "is not a list (it is " + Describe(*node) + ")");
        } else if (defaults && defaults->is_array()) {
          // Writing one element of an omitted list changes that element of
          // the default list, not the list as a whole.
          *node = *defaults;
        } else {
          *node = json::array();
        }
      }
      while (node->size() <= segment.index) {
        // A new fault is an object to be filled by further paths; elements of
        // other lists stay null until set, and loading names any left unset.
        node->push_back(prefix == "faults" || prefix == "vessels" ? json::object() : json());
      }
      node = &(*node)[segment.index];
      defaults = (defaults && defaults->is_array() && segment.index < defaults->size())
                     ? &(*defaults)[segment.index]
                     : nullptr;
      prefix = Element(prefix, segment.index);
    } else {
      if (!node->is_object()) {
        if (!node->is_null()) {
          throw InputError(source, prefix, "is not an object (it is " + Describe(*node) + ")");
        }
        // Backups are one value as a whole (a file's map replaces the
        // default map), so editing one receiver starts from the default map;
        // other objects default key by key and start empty.
        *node = (prefix == "topology.backups" && defaults && defaults->is_object())
                    ? *defaults
                    : json::object();
      }
      node = &(*node)[segment.key];
      if (defaults && defaults->is_object()) {
        const auto it = defaults->find(segment.key);
        defaults = it == defaults->end() ? nullptr : &*it;
      } else {
        defaults = nullptr;
      }
      prefix = Child(prefix, segment.key);
    }
  }
  *node = value;
  *doc = std::move(result);
}

std::pair<std::string, json> ParseSetArgument(const std::string& arg) {
  // The value may become a string of the run document, which must be UTF-8:
  // refused now rather than after the run.
  if (std::size_t bad = 0; !IsValidUtf8(arg, &bad)) {
    throw InputError("--set", "", "the argument is not valid UTF-8 (byte " +
                                      std::to_string(bad + 1) + ")");
  }
  const std::size_t eq = arg.find('=');
  if (eq == std::string::npos) throw InputError("--set", arg, "expected PATH=VALUE");
  std::string path = arg.substr(0, eq);
  if (path.empty()) throw InputError("--set", arg, "empty path before '='");
  const std::string text = arg.substr(eq + 1);
  if (const std::size_t at = TooDeepAt(text); at != std::string::npos) {
    throw InputError("--set", path, "the value has " + TooDeepMessage(text, at));
  }
  json value = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (value.is_discarded()) {
    ErrorLocator locator;
    json::sax_parse(text, &locator);
    if (locator.overflow) {
      throw InputError("--set", path,
                       "the number " + ElideForMessage(locator.token, 40) +
                           " is out of double's range");
    }
    value = text;
  }
  return {std::move(path), std::move(value)};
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
