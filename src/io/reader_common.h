// The scenario reader's own parts (not installed). One parser class reads a
// scenario document section by section; its members are defined in the file
// of their section:
//   src/io/scenario_reader.cc     the top level, the value checks, the checks
//                                 of a whole trial, and the public entry points
//   src/io/reader_layers.cc       horizon, upper, lower, integrator_dt
//   src/io/reader_formation.cc    formation, initial, topology
//   src/io/reader_network.cc      pv (the detectors), network
//   src/io/reader_conditions.cc   reference and its path, disturbance, sensing,
//                                 faults, success
//   src/io/reader_vessels.cc      controller, vessels (classes and hulls)
// Every failure is an InputError naming the file and the JSON path.
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <initializer_list>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/json_detail.h"
#include "usvdmpc/base/errors.h"
#include "usvdmpc/io/scenario_limits.h"
#include "usvdmpc/model/scenario.h"
#include "usvdmpc/net/topology.h"

namespace usvdmpc::internal {

using json = nlohmann::json;

// A short rendering of a value for messages: `string "ten"`, `2.5`, `a list`.
std::string Describe(const json& v);

std::string FormatNumber(double x);

// A count or a cap: 120000, 1.536e+10.
std::string FormatCount(double x);

// Strict reading of a scenario document.
class ScenarioParser {
 public:
  explicit ScenarioParser(const std::string& source) : source_(source) {}

  Scenario Parse(const json& doc);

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

  // The values of every section (scenario_reader.cc).
  void CheckKeys(const json& v,
                 const std::string& path,
                 std::initializer_list<const char*> allowed) const;
  void CheckKeys(const json& v,
                 const std::string& path,
                 const std::vector<std::string>& allowed) const;
  const json& List(const json& v, const std::string& path) const;
  std::string String(const json& v, const std::string& path) const;
  bool Boolean(const json& v, const std::string& path) const;
  double Number(const json& v, const std::string& path) const;
  double Positive(const json& v, const std::string& path) const;
  double NonNegative(const json& v, const std::string& path) const;
  int Integer(const json& v, const std::string& path, int lo, int hi) const;
  int Capped(const json& v, const std::string& path, int lo, int cap) const;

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

  // reader_layers.cc
  void ParseHorizon(const json& v, HorizonConfig* h) const;
  void ParseUpper(const json& v, UpperConfig* u) const;
  void ParseLower(const json& v, const HorizonConfig& horizon, LowerConfig* l) const;
  void CheckLowerHorizonDefaults(const Scenario& s) const;
  void ParseIntegratorDt(const json* v, Scenario* s) const;

  // reader_formation.cc
  void ParseFormation(const json& v, Scenario* s);
  void ParseInitial(const json* v, Scenario* s) const;
  int VesselId(const json& v, const std::string& path, int first_allowed, int n) const;
  void ParseTopology(const json* v, Scenario* s) const;
  int ReceiverKey(const std::string& key, const std::string& path, int n) const;

  // reader_network.cc
  void ParsePv(const json& v, PvConfig* pv) const;
  void ReadDetectorParameter(const json& v, const DetectorParameter& p, PvConfig* pv) const;
  double Probability(const json& v, const std::string& path) const;
  LatencyConfig ParseLatency(const json& v, const std::string& path) const;
  BurstConfig ParseBurst(const json& v, const std::string& path) const;
  void ParseNetwork(const json& v, Scenario* s) const;
  std::array<int, 2> Link(const json& v, const std::string& path, const Topology& topology) const;

  // reader_conditions.cc
  void ParseReference(const json& v, ReferenceConfig* r) const;
  void ParsePath(const json& v, std::vector<PathPiece>* pieces) const;
  void ParseDisturbance(const json& v, DisturbanceConfig* d) const;
  void ParseSensing(const json& v, SensingConfig* c) const;
  void ParseFaults(const json& v, Scenario* s) const;
  void ParseSuccess(const json& v, SuccessConfig* c) const;

  // reader_vessels.cc
  std::string Preset(const json& v, const std::string& path) const;
  void RelativeError(const json& v, const std::string& section, const char* key,
                     double* out) const;
  void ParseController(const json& v, const std::string& section, ControllerConfig* c) const;
  std::vector<int> VesselIds(const json& v, const std::string& path, int n) const;
  void ParseVessels(const json& v, bool unit_set, Scenario* s) const;
  template <std::size_t K>
  void ParseClassBounds(const json& v, const std::string& section, std::array<double, K>* lo,
                        std::array<double, K>* hi) const;

  // The checks of a whole trial (scenario_reader.cc).
  void CheckLowerSolver(const Scenario& s) const;
  void CheckLowerSolverFor(const Scenario& s, const std::string& vessel,
                           const std::string& whose) const;
  void CheckTrialWork(const Scenario& s) const;

  const std::string& source_;
  bool generated_formation_ = false;
};

}  // namespace usvdmpc::internal
