// The controller's and the mixed fleet's sections of a scenario: controller
// (model errors), and vessels (classes with their presets, hulls, controllers
// and bounds).
#include "io/reader_common.h"

#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include "usvdmpc/model/limits.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc::internal {

std::string ScenarioParser::Preset(const json& v, const std::string& path) const {
  std::string name = String(v, path);
  if (!IsKnownVesselPreset(name)) {
    Fail(path, "unknown vessel preset \"" + name + "\" (expected \"paper\" or \"cybership2\")");
  }
  return name;
}

// A relative error: the model's value times 1 + error, which must stay
// positive.
void ScenarioParser::RelativeError(const json& v, const std::string& section, const char* key,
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
void ScenarioParser::ParseController(const json& v, const std::string& section,
                                     ControllerConfig* c) const {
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
std::vector<int> ScenarioParser::VesselIds(const json& v, const std::string& path, int n) const {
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
void ScenarioParser::ParseVessels(const json& v, bool unit_set, Scenario* s) const {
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
void ScenarioParser::ParseClassBounds(const json& v, const std::string& section,
                                      std::array<double, K>* lo,
                                      std::array<double, K>* hi) const {
  CheckKeys(v, section, {"input_min", "input_max"});
  if (const json* b = Find(v, "input_min")) *lo = Vector<K>(*b, Child(section, "input_min"));
  if (const json* b = Find(v, "input_max")) *hi = Vector<K>(*b, Child(section, "input_max"));
  CheckBounds(*lo, *hi, section);
}

}  // namespace usvdmpc::internal
