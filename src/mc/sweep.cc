#include "usvdmpc/mc/sweep.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <utility>

#include "usvdmpc/base/rng.h"
#include "usvdmpc/io/scenario_io.h"

namespace usvdmpc {

using nlohmann::json;
using nlohmann::ordered_json;

namespace {

const char* const kSweepKeys[] = {"scenario", "seed", "trials",     "grid", "random",
                                  "stop",     "name", "description"};

// grid["pv.sigma"]: the scenario path is quoted because it has dots itself.
std::string Key(const std::string& section, const std::string& path) {
  return section + "[" + json(path).dump() + "]";
}
std::string Index(const std::string& path, size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

// The value at a scenario path ("pv.sigma", "faults[0].start") of a
// document, or null where the document has none.
json ValueAtPath(const json& doc, const std::string& path) {
  const json* node = &doc;
  size_t i = 0;
  while (i < path.size()) {
    if (path[i] == '.') {
      ++i;
      continue;
    }
    if (path[i] == '[') {
      const size_t close = path.find(']', i);
      if (close == std::string::npos || !node->is_array()) return nullptr;
      const size_t k = std::stoul(path.substr(i + 1, close - i - 1));
      if (k >= node->size()) return nullptr;
      node = &(*node)[k];
      i = close + 1;
      continue;
    }
    size_t end = i;
    while (end < path.size() && path[end] != '.' && path[end] != '[') ++end;
    const std::string key = path.substr(i, end - i);
    if (!node->is_object() || !node->contains(key)) return nullptr;
    node = &(*node)[key];
    i = end;
  }
  return *node;
}

// If `path` is faults[j]…, sets *j and returns true.
bool FaultIndexOf(const std::string& path, size_t* j) {
  static const std::string kPrefix = "faults[";
  if (path.compare(0, kPrefix.size(), kPrefix) != 0) return false;
  const size_t close = path.find(']', kPrefix.size());
  if (close == std::string::npos || close == kPrefix.size()) return false;
  size_t value = 0;
  for (size_t i = kPrefix.size(); i < close; ++i) {
    if (path[i] < '0' || path[i] > '9') return false;
    value = value * 10 + static_cast<size_t>(path[i] - '0');
  }
  *j = value;
  return true;
}

// The location of the grid key: grid["…"] for one grid, grid[i]["…"] for a list.
std::string GridKey(const SweepSpec& spec, size_t grid, const std::string& path) {
  return Key(spec.grid_is_list ? "grid[" + std::to_string(grid) + "]" : "grid", path);
}

// Whether draw `d` applies in a cell (the faults rule of sweep.h).
bool DrawApplies(const SweepSpec& spec, const CellLocation& at, const DrawSpec& d) {
  size_t fault = 0;
  if (!FaultIndexOf(d.path, &fault)) return true;
  const SubGrid& g = spec.grids[at.grid];
  for (size_t a = 0; a < g.axes.size(); ++a) {
    if (g.axes[a].path != "faults") continue;
    const json& faults = g.axes[a].values[at.coordinates[a]];
    if (faults.is_array() && faults.size() <= fault) return false;
  }
  return true;
}

// The middle of [lo, hi] without overflow for any int64 bounds.
int64_t Midpoint(int64_t lo, int64_t hi) {
  const uint64_t span = static_cast<uint64_t>(hi) - static_cast<uint64_t>(lo);
  return static_cast<int64_t>(static_cast<uint64_t>(lo) + span / 2);
}

// The value a draw takes for validation when it is not the one being
// probed: the middle of its range or its first choice.
json TypicalValue(const DrawSpec& d) {
  switch (d.kind) {
    case DrawKind::kUniform:
      return 0.5 * d.a + 0.5 * d.b;
    case DrawKind::kUniformInt:
      return Midpoint(d.lo, d.hi);
    case DrawKind::kNormal:
      return d.a;
    case DrawKind::kChoice:
    case DrawKind::kEdges:
      return d.choices.front();
  }
  return nullptr;
}

// The values a draw is probed at, each with its location in the sweep file.
std::vector<std::pair<json, std::string>> ProbeValues(const DrawSpec& d) {
  const std::string at = Key("random", d.path) + "." + DrawKindName(d.kind);
  std::vector<std::pair<json, std::string>> probes;
  switch (d.kind) {
    case DrawKind::kUniform:
      probes = {{json(d.a), Index(at, 0)}, {json(d.b), Index(at, 1)}};
      break;
    case DrawKind::kUniformInt:
      probes = {{json(d.lo), Index(at, 0)}, {json(d.hi), Index(at, 1)}};
      break;
    case DrawKind::kNormal:
      break;  // unbounded: only the mean is checked
    case DrawKind::kChoice:
      for (size_t i = 0; i < d.choices.size(); ++i) probes.emplace_back(d.choices[i], Index(at, i));
      break;
    case DrawKind::kEdges:
      for (const json& edge : d.choices)
        probes.emplace_back(edge, at + " (edge " + edge.dump() + ")");
      break;
  }
  return probes;
}

// Links of the normal topology of a scenario document: listed, default or
// generated from its formation (a cell's own: its grid may regenerate the
// fleet). A document whose topology does not resolve gives its listed or
// default links; its trials are invalid anyway.
std::vector<json> EdgesOf(const json& doc) {
  try {
    std::vector<json> out;
    for (const auto& e : ResolvedEdges(doc, "scenario")) out.push_back(json::array({e[0], e[1]}));
    return out;
  } catch (const InputError&) {
    const json* edges = &ScenarioDefaults()["topology"]["edges"];
    if (doc.contains("topology") && doc["topology"].is_object() &&
        doc["topology"].contains("edges") && doc["topology"]["edges"].is_array()) {
      edges = &doc["topology"]["edges"];
    }
    return std::vector<json>(edges->begin(), edges->end());
  }
}

bool HasEdgeDraw(const SweepSpec& spec) {
  return std::any_of(spec.random.begin(), spec.random.end(),
                     [](const DrawSpec& d) { return d.kind == DrawKind::kEdges; });
}

class SweepParser {
 public:
  SweepParser(std::string source, std::string base_dir)
      : source_(std::move(source)), base_dir_(std::move(base_dir)) {}

  SweepSpec Parse(const ordered_json& doc) {
    if (!doc.is_object()) Fail("", "a sweep must be a JSON object");
    for (const auto& item : doc.items()) {
      if (std::find(std::begin(kSweepKeys), std::end(kSweepKeys), item.key()) ==
          std::end(kSweepKeys)) {
        Fail(item.key(),
             "unknown key (a sweep has scenario, seed, trials, grid, random, stop, name, "
             "description)");
      }
    }
    SweepSpec spec;
    spec.source = source_;
    spec.as_given = json(doc);
    for (const char* required : {"scenario", "seed", "trials"}) {
      if (!doc.contains(required)) Fail(required, "required");
    }
    if (doc.contains("name")) spec.name = String(doc["name"], "name");
    if (doc.contains("description")) spec.description = String(doc["description"], "description");
    spec.seed = Seed(doc["seed"]);
    spec.trials = Trials(doc["trials"]);
    ParseBase(doc["scenario"], &spec);
    if (doc.contains("grid")) {
      ParseGrid(doc["grid"], &spec);
    } else {
      spec.grids.emplace_back();  // one cell: the base itself
    }
    if (doc.contains("random")) ParseRandom(doc["random"], &spec);
    if (doc.contains("stop")) spec.stop = ParseStop(doc["stop"], spec.trials);
    long long cells = 0;
    for (SubGrid& g : spec.grids) {
      g.cells = 1;
      for (const GridAxis& axis : g.axes) {
        g.cells *= static_cast<long long>(axis.values.size());
        if (g.cells > kMaxCells) break;
      }
      cells += g.cells;
      if (cells > kMaxCells) Fail("grid", "more than " + std::to_string(kMaxCells) + " cells");
    }
    if (cells * spec.trials > kMaxTotalTrials) {
      Fail("trials", std::to_string(cells) + " cells x " + std::to_string(spec.trials) +
                         " trials is more than " + std::to_string(kMaxTotalTrials));
    }
    FillParamDefaults(&spec);
    return spec;
  }

  // The pieces below are also ParseDrawSpec and ParseBaseScenario.
  [[noreturn]] void Fail(const std::string& path, const std::string& message) const {
    throw InputError(source_, path, message);
  }

  std::string String(const ordered_json& v, const std::string& path) const {
    if (!v.is_string()) Fail(path, "must be a string");
    return v.get<std::string>();
  }

  uint64_t Seed(const ordered_json& v) const {
    if (v.is_number_unsigned()) return v.get<uint64_t>();
    if (v.is_number_integer() && v.get<int64_t>() >= 0) return v.get<uint64_t>();
    Fail("seed", "must be a non-negative integer (64-bit), got " + v.dump());
  }

  int Trials(const ordered_json& v) const {
    if (!v.is_number_integer() || v.get<int64_t>() < 1 || v.get<int64_t>() > kMaxTrialsPerCell) {
      Fail("trials",
           "must be an integer in [1, " + std::to_string(kMaxTrialsPerCell) + "], got " + v.dump());
    }
    return static_cast<int>(v.get<int64_t>());
  }

  void ParseBase(const ordered_json& v, SweepSpec* spec) const {
    ParseBase(v, &spec->base, &spec->base_source);
  }

  void ParseBase(const ordered_json& v, json* base, std::string* base_source) const {
    if (v.is_string()) {
      std::filesystem::path file = v.get<std::string>();
      if (file.empty()) Fail("scenario", "empty path");
      if (file.is_relative()) file = std::filesystem::path(base_dir_) / file;
      *base_source = file.lexically_normal().string();
      try {
        *base = ReadJsonFile(*base_source);
      } catch (const InputError& e) {
        Fail("scenario", std::string("cannot read the base scenario: ") + e.what());
      }
      if (!base->is_object()) Fail("scenario", *base_source + " is not a JSON object");
    } else if (v.is_object()) {
      *base = json(v);
      *base_source = source_;
    } else {
      Fail("scenario", "must be a file path or an inline scenario object");
    }
  }

  void CheckPath(const std::string& location, const std::string& path) const {
    std::string why;
    if (!IsValidScenarioPath(path, &why)) Fail(location, "unknown scenario path (" + why + ")");
  }

  // `grid`: one object (its product is the cells) or a list of objects (the
  // cells are the concatenation of their products).
  void ParseGrid(const ordered_json& v, SweepSpec* spec) const {
    if (v.is_array()) {
      if (v.empty()) Fail("grid", "a list of grids must not be empty");
      spec->grid_is_list = true;
      for (size_t i = 0; i < v.size(); ++i) {
        spec->grids.push_back(ParseSubGrid(v[i], i, true));
      }
      return;
    }
    spec->grids.push_back(ParseSubGrid(v, 0, false));
  }

  SubGrid ParseSubGrid(const ordered_json& v, size_t index, bool in_list) const {
    const std::string where = in_list ? "grid[" + std::to_string(index) + "]" : "grid";
    if (!v.is_object()) {
      Fail(where, in_list ? "must be an object: scenario path -> list of values"
                          : "must be an object (scenario path -> list of values) or a list of "
                            "such objects");
    }
    SubGrid g;
    for (const auto& item : v.items()) {
      const std::string location = Key(where, item.key());
      CheckPath(location, item.key());
      const ordered_json& values = item.value();
      if (!values.is_array() || values.empty()) {
        Fail(location, "must be a non-empty list of values");
      }
      GridAxis axis;
      axis.path = item.key();
      for (const ordered_json& value : values) axis.values.emplace_back(value);
      g.axes.push_back(std::move(axis));
    }
    return g;
  }

  StopRule ParseStop(const ordered_json& v, int trials) const {
    if (!v.is_object()) Fail("stop", "must be an object {rate, ci_width, every}");
    for (const auto& item : v.items()) {
      if (item.key() != "rate" && item.key() != "ci_width" && item.key() != "every") {
        Fail("stop." + item.key(), "unknown key (stop has rate, ci_width, every)");
      }
    }
    StopRule rule;
    if (!v.contains("rate") || !v["rate"].is_string()) {
      Fail("stop.rate", "required: one of \"success\", \"detection\", \"late_detection\", "
                        "\"false_alarm\"");
    }
    rule.rate = v["rate"].get<std::string>();
    if (rule.rate != "success" && rule.rate != "detection" && rule.rate != "late_detection" &&
        rule.rate != "false_alarm") {
      Fail("stop.rate", "unknown rate \"" + rule.rate +
                            "\" (expected success, detection, late_detection or false_alarm)");
    }
    if (!v.contains("ci_width")) Fail("stop.ci_width", "required");
    rule.ci_width = FiniteNumber(v["ci_width"], "stop.ci_width");
    if (!(rule.ci_width > 0.0 && rule.ci_width <= 1.0)) {
      Fail("stop.ci_width", "must be in (0, 1], got " + v["ci_width"].dump());
    }
    if (v.contains("every")) {
      const int64_t every = Integer(v["every"], "stop.every");
      if (every < 1 || every > trials) {
        Fail("stop.every", "must be in [1, trials = " + std::to_string(trials) + "], got " +
                               std::to_string(every));
      }
      rule.every = static_cast<int>(every);
    }
    rule.every = std::min(rule.every, trials);
    return rule;
  }

  // The base scenario's value at each grid path: its file's, else the
  // default; null where neither has one (an omitted fault, say).
  static void FillParamDefaults(SweepSpec* spec) {
    for (const SubGrid& g : spec->grids) {
      for (const GridAxis& axis : g.axes) {
        if (std::find(spec->param_keys.begin(), spec->param_keys.end(), axis.path) !=
            spec->param_keys.end()) {
          continue;
        }
        spec->param_keys.push_back(axis.path);
        json value = ValueAtPath(spec->base, axis.path);
        if (value.is_null()) value = ValueAtPath(ScenarioDefaults(), axis.path);
        spec->param_defaults[axis.path] = value;
      }
    }
  }

  void ParseRandom(const ordered_json& v, SweepSpec* spec) const {
    if (!v.is_object()) Fail("random", "must be an object: scenario path -> draw");
    for (const auto& item : v.items()) {
      const std::string location = Key("random", item.key());
      CheckPath(location, item.key());
      for (const SubGrid& g : spec->grids) {
        for (const GridAxis& axis : g.axes) {
          if (axis.path == item.key()) Fail(location, "is also a grid key");
        }
      }
      spec->random.push_back(ParseDraw(item.key(), location, item.value(), spec->base));
    }
  }

  double FiniteNumber(const ordered_json& v, const std::string& location) const {
    if (!v.is_number() || !std::isfinite(v.get<double>())) {
      Fail(location, "must be a finite number, got " + v.dump());
    }
    return v.get<double>();
  }

  int64_t Integer(const ordered_json& v, const std::string& location) const {
    if (!v.is_number_integer() ||
        (v.is_number_unsigned() &&
         v.get<uint64_t>() > static_cast<uint64_t>(std::numeric_limits<int64_t>::max()))) {
      Fail(location, "must be an integer, got " + v.dump());
    }
    return v.get<int64_t>();
  }

  void Pair(const ordered_json& v, const std::string& location, const char* shape) const {
    if (!v.is_array() || v.size() != 2) Fail(location, std::string("expected ") + shape);
  }

  DrawSpec ParseDraw(const std::string& path,
                     const std::string& location,
                     const ordered_json& v,
                     const json& base) const {
    if (!v.is_object() || v.size() != 1) {
      Fail(location,
           "a draw is an object with one key: {\"uniform\": [a, b]}, {\"uniform_int\": [a, b]}, "
           "{\"normal\": [mean, std]}, {\"choice\": [...]} or {\"choice\": \"edges\"}");
    }
    const std::string kind = v.begin().key();
    const ordered_json& arg = v.begin().value();
    const std::string at = location + "." + kind;
    DrawSpec d;
    d.path = path;
    if (kind == "uniform") {
      d.kind = DrawKind::kUniform;
      Pair(arg, at, "[a, b]");
      d.a = FiniteNumber(arg[0], Index(at, 0));
      d.b = FiniteNumber(arg[1], Index(at, 1));
      if (d.a > d.b) Fail(at, "a > b: " + arg.dump());
    } else if (kind == "uniform_int") {
      d.kind = DrawKind::kUniformInt;
      Pair(arg, at, "[a, b] (integers, inclusive)");
      d.lo = Integer(arg[0], Index(at, 0));
      d.hi = Integer(arg[1], Index(at, 1));
      if (d.lo > d.hi) Fail(at, "a > b: " + arg.dump());
    } else if (kind == "normal") {
      d.kind = DrawKind::kNormal;
      Pair(arg, at, "[mean, std]");
      d.a = FiniteNumber(arg[0], Index(at, 0));
      d.b = FiniteNumber(arg[1], Index(at, 1));
      if (d.b < 0) Fail(Index(at, 1), "the standard deviation must be >= 0");
    } else if (kind == "choice") {
      if (arg.is_string() && arg.get<std::string>() == "edges") {
        d.kind = DrawKind::kEdges;
        d.choices = EdgesOf(base);
        if (d.choices.empty()) Fail(at, "the base scenario's topology has no edges");
      } else if (arg.is_array()) {
        if (arg.empty()) Fail(at, "an empty list");
        d.kind = DrawKind::kChoice;
        for (const ordered_json& c : arg) d.choices.emplace_back(c);
      } else {
        Fail(at, "expected a list of values or \"edges\"");
      }
    } else {
      Fail(location + "." + kind,
           "unknown draw \"" + kind + "\" (expected uniform, uniform_int, normal or choice)");
    }
    return d;
  }

  std::string source_, base_dir_;
};

// Applies `value` at `path`, naming the sweep location in errors.
void Apply(json* doc,
           const std::string& path,
           const json& value,
           const std::string& source,
           const std::string& location) {
  try {
    SetScenarioPath(doc, path, value, source);
  } catch (const InputError& e) {
    throw InputError(source, location, "cannot set " + path + ": " + e.message());
  }
}

// The sweep location to blame for a scenario error at `scenario_path`: the
// random or grid key that wrote there or above it, else the whole grid.
std::string Blame(const SweepSpec& spec, const CellLocation& at, const std::string& scenario_path) {
  const auto covers = [&](const std::string& key) {
    if (scenario_path.compare(0, key.size(), key) != 0) return false;
    return scenario_path.size() == key.size() || scenario_path[key.size()] == '.' ||
           scenario_path[key.size()] == '[';
  };
  for (const DrawSpec& d : spec.random) {
    if (covers(d.path)) return Key("random", d.path);
  }
  const SubGrid& g = spec.grids[at.grid];
  for (size_t a = 0; a < g.axes.size(); ++a) {
    if (covers(g.axes[a].path)) {
      return Index(GridKey(spec, at.grid, g.axes[a].path), at.coordinates[a]);
    }
  }
  if (g.axes.empty()) return "scenario";
  return spec.grid_is_list ? "grid[" + std::to_string(at.grid) + "]" : "grid";
}

// Writes trial draws into a cell's document (the faults rule of sweep.h
// decides which apply); lists the paths it skipped in *not_applied.
void ApplyDraws(const SweepSpec& spec,
                const CellLocation& at,
                const std::vector<json>& draws,
                json* doc,
                std::vector<std::string>* not_applied) {
  for (size_t i = 0; i < spec.random.size(); ++i) {
    const DrawSpec& d = spec.random[i];
    if (DrawApplies(spec, at, d)) {
      Apply(doc, d.path, draws[i], spec.source, Key("random", d.path));
    } else if (not_applied) {
      not_applied->push_back(d.path);
    }
  }
}

std::string CellLabel(const SweepSpec& spec, long long cell) {
  return "cell " + std::to_string(cell) + " " + CellParams(spec, cell).dump();
}

// FNV-1a, 64 bits.
uint64_t Fnv1a(const std::string& text) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : text) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

}  // namespace

const char* DrawKindName(DrawKind kind) {
  switch (kind) {
    case DrawKind::kUniform:
      return "uniform";
    case DrawKind::kUniformInt:
      return "uniform_int";
    case DrawKind::kNormal:
      return "normal";
    case DrawKind::kChoice:
    case DrawKind::kEdges:
      return "choice";
  }
  return "?";
}

DrawSpec ParseDrawSpec(const std::string& path,
                       const std::string& location,
                       const ordered_json& draw,
                       const json& base,
                       const std::string& source) {
  return SweepParser(source, "").ParseDraw(path, location, draw, base);
}

void ParseBaseScenario(const ordered_json& value,
                       const std::string& source,
                       const std::string& base_dir,
                       json* base,
                       std::string* base_source) {
  SweepParser(source, base_dir).ParseBase(value, base, base_source);
}

bool LooksLikeSweep(const json& doc) {
  if (!doc.is_object()) return false;
  for (const char* key : {"grid", "random", "trials", "scenario", "seed"}) {
    if (doc.contains(key)) return true;
  }
  return false;
}

SweepSpec SweepFromJson(const ordered_json& doc,
                        const std::string& source,
                        const std::string& base_dir) {
  return SweepParser(source, base_dir).Parse(doc);
}

SweepSpec LoadSweep(const std::string& file) {
  // The key order is kept: the cell order and the draw substreams depend on
  // it.
  const ordered_json doc = ParseOrderedJsonText(ReadTextFile(file), file);
  const std::filesystem::path path = std::filesystem::absolute(file).lexically_normal();
  // Every trial line names the sweep file, and JSON strings are UTF-8.
  if (!IsValidUtf8(path.string())) {
    throw InputError(file, "", "the file's name is not valid UTF-8 (trial lines record it)");
  }
  SweepSpec spec = SweepFromJson(doc, file, path.parent_path().string());
  spec.file_path = path.string();
  return spec;
}

long long CellCount(const SweepSpec& spec) {
  long long cells = 0;
  for (const SubGrid& g : spec.grids) cells += g.cells;
  return cells;
}

long long TotalTrials(const SweepSpec& spec) { return CellCount(spec) * spec.trials; }

CellLocation LocateCell(const SweepSpec& spec, long long cell) {
  CellLocation at;
  for (at.grid = 0; at.grid < spec.grids.size(); ++at.grid) {
    if (cell < spec.grids[at.grid].cells) break;
    cell -= spec.grids[at.grid].cells;
  }
  if (at.grid == spec.grids.size()) throw std::out_of_range("LocateCell: no such cell");
  const SubGrid& g = spec.grids[at.grid];
  at.coordinates.assign(g.axes.size(), 0);
  for (size_t a = g.axes.size(); a-- > 0;) {
    const long long size = static_cast<long long>(g.axes[a].values.size());
    at.coordinates[a] = static_cast<size_t>(cell % size);
    cell /= size;
  }
  return at;
}

json CellParams(const SweepSpec& spec, long long cell) {
  const CellLocation at = LocateCell(spec, cell);
  const SubGrid& g = spec.grids[at.grid];
  json params = json::object();
  for (const std::string& key : spec.param_keys) params[key] = spec.param_defaults[key];
  for (size_t a = 0; a < g.axes.size(); ++a) {
    params[g.axes[a].path] = g.axes[a].values[at.coordinates[a]];
  }
  return params;
}

json CellDocument(const SweepSpec& spec, long long cell) {
  const CellLocation at = LocateCell(spec, cell);
  const SubGrid& g = spec.grids[at.grid];
  json doc = spec.base;
  for (size_t a = 0; a < g.axes.size(); ++a) {
    Apply(&doc, g.axes[a].path, g.axes[a].values[at.coordinates[a]], spec.source,
          Index(GridKey(spec, at.grid, g.axes[a].path), at.coordinates[a]));
  }
  return doc;
}

std::string SweepHash(const SweepSpec& spec) {
  json grids = json::array();
  for (const SubGrid& g : spec.grids) {
    json axes = json::array();
    for (const GridAxis& axis : g.axes) axes.push_back({axis.path, axis.values});
    grids.push_back(axes);
  }
  json random = json::array();
  for (const DrawSpec& d : spec.random) {
    random.push_back({d.path, static_cast<int>(d.kind), d.a, d.b, d.lo, d.hi, d.choices});
  }
  json stop = nullptr;
  if (spec.stop) stop = {spec.stop->rate, spec.stop->ci_width, spec.stop->every};
  const json resolved = {{"seed", spec.seed}, {"base", spec.base},  {"grids", grids},
                         {"random", random},  {"stop", stop}};
  char text[17];
  std::snprintf(text, sizeof text, "%016llx",
                static_cast<unsigned long long>(Fnv1a(resolved.dump())));
  return text;
}

std::vector<json> DrawValues(const SweepSpec& spec, uint64_t trial, const std::vector<json>* edges) {
  std::vector<json> values;
  values.reserve(spec.random.size());
  for (size_t i = 0; i < spec.random.size(); ++i) {
    const DrawSpec& d = spec.random[i];
    // Substream i of trial k: the value depends on (seed, k, i) alone, not on
    // what other keys drew, so appending a key changes no earlier draw.
    Rng rng(spec.seed, trial, StreamKind::kDraws, i);
    switch (d.kind) {
      case DrawKind::kUniform:
        values.emplace_back(rng.Uniform(d.a, d.b));
        break;
      case DrawKind::kUniformInt:
        values.emplace_back(rng.UniformInt(d.lo, d.hi));
        break;
      case DrawKind::kNormal:
        values.emplace_back(rng.Normal(d.a, d.b));
        break;
      case DrawKind::kChoice:
      case DrawKind::kEdges: {
        // An edge comes from the cell's own links when the caller has them.
        const std::vector<json>& from = d.kind == DrawKind::kEdges && edges ? *edges : d.choices;
        values.push_back(
            from[static_cast<size_t>(rng.UniformInt(0, static_cast<int64_t>(from.size()) - 1))]);
        break;
      }
    }
  }
  return values;
}

TrialDocument MakeTrialDocument(const SweepSpec& spec, long long cell, uint64_t trial) {
  TrialDocument out;
  out.scenario = CellDocument(spec, cell);
  std::vector<json> edges;
  if (HasEdgeDraw(spec)) edges = EdgesOf(out.scenario);
  const std::vector<json> draws = DrawValues(spec, trial, HasEdgeDraw(spec) ? &edges : nullptr);
  for (size_t i = 0; i < spec.random.size(); ++i) out.draws[spec.random[i].path] = draws[i];
  ApplyDraws(spec, LocateCell(spec, cell), draws, &out.scenario, &out.not_applied);
  return out;
}

void ValidateSweep(const SweepSpec& spec) {
  const long long cells = CellCount(spec);
  // Checked again here for a trial count set after parsing (--trials).
  if (spec.trials < 1 || spec.trials > kMaxTrialsPerCell || cells * spec.trials > kMaxTotalTrials) {
    throw InputError(spec.source, "trials",
                     std::to_string(cells) + " cells x " + std::to_string(spec.trials) +
                         " trials is outside [1, " + std::to_string(kMaxTotalTrials) +
                         "] (at most " + std::to_string(kMaxTrialsPerCell) + " per cell)");
  }
  for (long long cell = 0; cell < cells; ++cell) {
    const CellLocation at = LocateCell(spec, cell);
    const json cell_doc = CellDocument(spec, cell);
    std::vector<json> cell_edges;
    if (HasEdgeDraw(spec)) cell_edges = EdgesOf(cell_doc);
    const auto with_draws = [&](size_t probed, const json& probe_value,
                                const std::string& location) {
      json doc = cell_doc;
      for (size_t i = 0; i < spec.random.size(); ++i) {
        const DrawSpec& d = spec.random[i];
        if (!DrawApplies(spec, at, d)) continue;
        json typical = TypicalValue(d);
        if (d.kind == DrawKind::kEdges && !cell_edges.empty()) typical = cell_edges.front();
        Apply(&doc, d.path, i == probed ? probe_value : typical, spec.source,
              i == probed ? location : Key("random", d.path));
      }
      return doc;
    };
    // The cell with every draw at its typical value.
    try {
      ScenarioFromJson(with_draws(spec.random.size(), nullptr, ""), "scenario");
    } catch (const InputError& e) {
      throw InputError(spec.source, Blame(spec, at, e.json_path()),
                       "in " + CellLabel(spec, cell) + " the scenario is invalid: " +
                           (e.json_path().empty() ? "" : e.json_path() + ": ") + e.message());
    }
    // Each draw at its bounds or choices (a cell's own edges), the others
    // typical.
    for (size_t i = 0; i < spec.random.size(); ++i) {
      if (!DrawApplies(spec, at, spec.random[i])) continue;
      DrawSpec probed = spec.random[i];
      if (probed.kind == DrawKind::kEdges) probed.choices = cell_edges;
      for (const auto& [value, location] : ProbeValues(probed)) {
        try {
          ScenarioFromJson(with_draws(i, value, location), "scenario");
        } catch (const InputError& e) {
          throw InputError(
              spec.source, location,
              "the value " + value.dump() + " makes the scenario of " + CellLabel(spec, cell) +
                  " invalid: " + (e.json_path().empty() ? "" : e.json_path() + ": ") + e.message());
        }
      }
    }
  }
}

ReplayTrial ReplayFromLine(const std::string& text,
                           const std::string& source,
                           const std::vector<std::string>& sets) {
  const json record = ParseJsonText(text, source);
  if (!record.is_object() || !record.contains("scenario") || !record["scenario"].is_object() ||
      !record.contains("seed") || !record["seed"].is_number_unsigned() ||
      !record.contains("trial") || !record["trial"].is_number_unsigned()) {
    throw InputError(source, "", "not a usvdmpc.trial/2 line (needs scenario, seed and trial)");
  }
  ReplayTrial replay;
  replay.document = record["scenario"];
  for (const std::string& set : sets) {
    const auto [path, value] = ParseSetArgument(set);
    SetScenarioPath(&replay.document, path, value, "--set");
  }
  replay.scenario = ScenarioFromJson(replay.document, source);
  replay.options.seed = record["seed"].get<uint64_t>();
  replay.options.trial_index = record["trial"].get<uint64_t>();
  replay.options.record_trace = true;
  return replay;
}

ReplayTrial LoadReplay(const std::string& file,
                       long long line,
                       const std::vector<std::string>& sets) {
  struct stat st;
  if (::stat(file.c_str(), &st) == 0 && !S_ISREG(st.st_mode) && !S_ISFIFO(st.st_mode)) {
    throw InputError(file, "", "cannot read trials from it: it is not a regular file");
  }
  std::ifstream in(file, std::ios::binary);
  if (!in.is_open()) {
    throw InputError(file, "", std::string("cannot open file: ") + std::strerror(errno));
  }
  if (line < 1) throw InputError(file, "", "line numbers start at 1");
  std::string text;
  long long number = 0;
  while (number < line && std::getline(in, text)) ++number;
  if (number < line) {
    throw InputError(file, "",
                     "has " + std::to_string(number) + " lines, not " + std::to_string(line));
  }
  return ReplayFromLine(text, file + ":" + std::to_string(line), sets);
}

}  // namespace usvdmpc
