// The path grammar of --set and of sweep axes ("faults[0].start") and the
// schema it is checked against: the defaults document with markers for its
// variable-length parts.
#include "usvdmpc/io/scenario_paths.h"

#include <algorithm>
#include <cstddef>
#include <regex>
#include <string>
#include <utility>
#include <vector>

#include "base/json_detail.h"
#include "io/reader_common.h"
#include "usvdmpc/base/json.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/model/limits.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {

using nlohmann::json;
using internal::Child;
using internal::Describe;
using internal::Element;
using internal::ErrorLocator;
using internal::TooDeepAt;
using internal::TooDeepMessage;

namespace {

// Largest list index a path may name (faults[k] and friends); a typo such as
// faults[100000000] would otherwise allocate that many elements.
constexpr std::size_t kMaxPathIndex = 9999;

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

// A receiver id of topology.backups: at most two digits, so the fleet's cap
// must stay below 100 for every id to have its key.
static_assert(kMaxVessels <= 99, "IsVesselIdKey reads vessel ids of at most two digits");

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

}  // namespace usvdmpc
