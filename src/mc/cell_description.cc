#include "mc/cell_description.h"

#include <algorithm>

#include "usvdmpc/io/scenario_io.h"

namespace usvdmpc {

using nlohmann::json;

namespace {

// True when a draw sets `path` or a section holding it.
bool DrawnAt(const SweepSpec& spec, const std::string& path) {
  return std::any_of(spec.random.begin(), spec.random.end(), [&](const DrawSpec& d) {
    return d.path == path || path.compare(0, d.path.size() + 1, d.path + ".") == 0;
  });
}

std::optional<Scenario> Resolve(const json& doc, const SweepSpec& spec) {
  try {
    return ScenarioFromJson(doc, spec.source);
  } catch (const InputError&) {
    return std::nullopt;
  }
}

}  // namespace

const char* CellDescription::threshold_key() const {
  return detector ? DescriptorOf(*detector).threshold_key : nullptr;
}

CellDescription DescribeCell(const SweepSpec& spec, long long cell) {
  const json doc = CellDocument(spec, cell);
  std::optional<Scenario> s = Resolve(doc, spec);
  if (!s) s = Resolve(MakeTrialDocument(spec, cell, 0).scenario, spec);
  CellDescription d;
  if (!s) {
    const json* faults = doc.is_object() && doc.contains("faults") ? &doc["faults"] : nullptr;
    d.faults_per_trial = faults && faults->is_array() ? static_cast<long long>(faults->size()) : 0;
    return d;
  }
  d.faults_per_trial = static_cast<long long>(s->faults.size());
  for (const FaultConfig& f : s->faults) d.fault_types.push_back(f.type);
  d.length_unit = s->length_unit;
  if (DrawnAt(spec, "algorithm")) return d;
  d.algorithm = s->algorithm;
  if (FeaturesOf(s->algorithm).post_verification && !DrawnAt(spec, "pv.detector")) {
    d.detector = s->pv.detector;
    d.threshold = DescriptorOf(s->pv.detector).threshold(s->pv);
  }
  return d;
}

void WriteCellDescription(const CellDescription& d, json* cell) {
  (*cell)["detector"] = d.detector ? json(DescriptorOf(*d.detector).name) : json(nullptr);
  (*cell)["faults_per_trial"] = d.faults_per_trial;
  (*cell)["length_unit"] = d.length_unit;
}

CellDescription CellDescriptionFromJson(const json& cell) {
  CellDescription d;
  if (!cell.is_object()) return d;
  if (cell.contains("detector") && cell["detector"].is_string()) {
    d.detector = DetectorKindFromName(cell["detector"].get<std::string>());
  }
  if (cell.contains("faults_per_trial") && cell["faults_per_trial"].is_number_integer()) {
    d.faults_per_trial = cell["faults_per_trial"].get<long long>();
  }
  if (cell.contains("length_unit") && cell["length_unit"].is_string()) {
    d.length_unit = cell["length_unit"].get<std::string>();
  }
  return d;
}

}  // namespace usvdmpc
