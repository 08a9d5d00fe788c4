#include "usvdmpc/sweep.h"

#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "usvdmpc/build_info.h"
#include "usvdmpc/rng.h"
#include "usvdmpc/run_output.h"
#include "usvdmpc/scenario_io.h"

namespace usvdmpc {

using nlohmann::json;
using nlohmann::ordered_json;

namespace {

// Limits that keep a mistyped sweep from asking for absurd work or memory.
constexpr int kMaxTrialsPerCell = 10'000'000;
constexpr long long kMaxCells = 1'000'000;
constexpr long long kMaxTotalTrials = 100'000'000;

const char* const kSweepKeys[] = {"scenario", "seed", "trials",     "grid",
                                  "random",   "name", "description"};

// grid["pv.sigma"]: the scenario path is quoted because it has dots itself.
std::string Key(const std::string& section, const std::string& path) {
  return section + "[" + json(path).dump() + "]";
}
std::string Index(const std::string& path, size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

// JSON has no NaN or infinity (SPEC §13): they are written as null.
json Number(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

json Interval(const std::array<double, 2>& ci) {
  if (!std::isfinite(ci[0]) || !std::isfinite(ci[1])) return nullptr;
  return json::array({ci[0], ci[1]});
}

// A rate x / n with its Wilson interval; both null when n = 0.
json Rate(long long x, long long n) {
  return n > 0 ? json(static_cast<double>(x) / static_cast<double>(n)) : json(nullptr);
}
json RateInterval(long long x, long long n) {
  return n > 0 ? Interval(WilsonInterval(x, n)) : json(nullptr);
}

// {mean, p50, p95, max} of a sample (nulls when empty).
json Stats(const std::vector<double>& samples) {
  const SampleSummary s = Summarize(samples);
  return {{"mean", Number(s.mean)},
          {"p50", Number(s.p50)},
          {"p95", Number(s.p95)},
          {"max", Number(s.max)}};
}

json HistogramJson(const LogHistogram& h) {
  return {{"count", h.count()},
          {"mean", Number(h.mean())},
          {"p50", Number(h.Percentile(0.50))},
          {"p95", Number(h.Percentile(0.95))},
          {"p99", Number(h.Percentile(0.99))},
          {"max", Number(h.max())}};
}

std::string DrawKindName(DrawKind kind) {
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

// The index of each grid axis's value in `cell` (last axis fastest).
std::vector<size_t> CellCoordinates(const SweepSpec& spec, long long cell) {
  std::vector<size_t> coordinates(spec.grid.size(), 0);
  for (size_t a = spec.grid.size(); a-- > 0;) {
    const long long size = static_cast<long long>(spec.grid[a].values.size());
    coordinates[a] = static_cast<size_t>(cell % size);
    cell /= size;
  }
  return coordinates;
}

// Whether draw `d` applies in a cell (the faults rule of sweep.h).
bool DrawApplies(const SweepSpec& spec, const std::vector<size_t>& coordinates, const DrawSpec& d) {
  size_t fault = 0;
  if (!FaultIndexOf(d.path, &fault)) return true;
  for (size_t a = 0; a < spec.grid.size(); ++a) {
    if (spec.grid[a].path != "faults") continue;
    const json& faults = spec.grid[a].values[coordinates[a]];
    if (faults.is_array() && faults.size() <= fault) return false;
  }
  return true;
}

// The value a draw takes for validation when it is not the one being
// probed: the middle of its range or its first choice.
json TypicalValue(const DrawSpec& d) {
  switch (d.kind) {
    case DrawKind::kUniform:
      return 0.5 * (d.a + d.b);
    case DrawKind::kUniformInt:
      return d.lo + (d.hi - d.lo) / 2;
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

// Links of the normal topology of a scenario document (the default ones
// when the document does not list any).
std::vector<json> EdgesOf(const json& doc) {
  const json* edges = &ScenarioDefaults()["topology"]["edges"];
  if (doc.contains("topology") && doc["topology"].is_object() &&
      doc["topology"].contains("edges") && doc["topology"]["edges"].is_array()) {
    edges = &doc["topology"]["edges"];
  }
  return std::vector<json>(edges->begin(), edges->end());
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
             "unknown key (a sweep has scenario, seed, trials, grid, random, name, description)");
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
    if (doc.contains("grid")) ParseGrid(doc["grid"], &spec);
    if (doc.contains("random")) ParseRandom(doc["random"], &spec);
    long long cells = 1;
    for (const GridAxis& axis : spec.grid) {
      cells *= static_cast<long long>(axis.values.size());
      if (cells > kMaxCells) {
        Fail("grid", "more than " + std::to_string(kMaxCells) + " cells");
      }
    }
    if (cells * spec.trials > kMaxTotalTrials) {
      Fail("trials", std::to_string(cells) + " cells x " + std::to_string(spec.trials) +
                         " trials is more than " + std::to_string(kMaxTotalTrials));
    }
    return spec;
  }

 private:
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
    if (v.is_string()) {
      std::filesystem::path file = v.get<std::string>();
      if (file.empty()) Fail("scenario", "empty path");
      if (file.is_relative()) file = std::filesystem::path(base_dir_) / file;
      spec->base_source = file.lexically_normal().string();
      try {
        spec->base = ReadJsonFile(spec->base_source);
      } catch (const InputError& e) {
        Fail("scenario", std::string("cannot read the base scenario: ") + e.what());
      }
      if (!spec->base.is_object()) Fail("scenario", spec->base_source + " is not a JSON object");
    } else if (v.is_object()) {
      spec->base = json(v);
      spec->base_source = source_;
    } else {
      Fail("scenario", "must be a file path or an inline scenario object");
    }
  }

  void CheckPath(const std::string& location, const std::string& path) const {
    std::string why;
    if (!IsValidScenarioPath(path, &why)) Fail(location, "unknown scenario path (" + why + ")");
  }

  void ParseGrid(const ordered_json& v, SweepSpec* spec) const {
    if (!v.is_object()) Fail("grid", "must be an object: scenario path -> list of values");
    for (const auto& item : v.items()) {
      const std::string location = Key("grid", item.key());
      CheckPath(location, item.key());
      const ordered_json& values = item.value();
      if (!values.is_array() || values.empty()) {
        Fail(location, "must be a non-empty list of values");
      }
      GridAxis axis;
      axis.path = item.key();
      for (const ordered_json& value : values) axis.values.emplace_back(value);
      spec->grid.push_back(std::move(axis));
    }
  }

  void ParseRandom(const ordered_json& v, SweepSpec* spec) const {
    if (!v.is_object()) Fail("random", "must be an object: scenario path -> draw");
    for (const auto& item : v.items()) {
      const std::string location = Key("random", item.key());
      CheckPath(location, item.key());
      for (const GridAxis& axis : spec->grid) {
        if (axis.path == item.key()) Fail(location, "is also a grid key");
      }
      spec->random.push_back(ParseDraw(item.key(), location, item.value(), *spec));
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
                     const SweepSpec& spec) const {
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
        d.choices = EdgesOf(spec.base);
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
std::string Blame(const SweepSpec& spec,
                  const std::vector<size_t>& coordinates,
                  const std::string& scenario_path) {
  const auto covers = [&](const std::string& key) {
    if (scenario_path.compare(0, key.size(), key) != 0) return false;
    return scenario_path.size() == key.size() || scenario_path[key.size()] == '.' ||
           scenario_path[key.size()] == '[';
  };
  for (const DrawSpec& d : spec.random) {
    if (covers(d.path)) return Key("random", d.path);
  }
  for (size_t a = 0; a < spec.grid.size(); ++a) {
    if (covers(spec.grid[a].path)) return Index(Key("grid", spec.grid[a].path), coordinates[a]);
  }
  return spec.grid.empty() ? "scenario" : "grid";
}

// Writes trial draws into a cell's document (the faults rule of sweep.h
// decides which apply); lists the paths it skipped in *not_applied.
void ApplyDraws(const SweepSpec& spec,
                const std::vector<size_t>& coordinates,
                const std::vector<json>& draws,
                json* doc,
                std::vector<std::string>* not_applied) {
  for (size_t i = 0; i < spec.random.size(); ++i) {
    const DrawSpec& d = spec.random[i];
    if (DrawApplies(spec, coordinates, d)) {
      Apply(doc, d.path, draws[i], spec.source, Key("random", d.path));
    } else if (not_applied) {
      not_applied->push_back(d.path);
    }
  }
}

std::string CellLabel(const SweepSpec& spec, long long cell) {
  return "cell " + std::to_string(cell) + " " + CellParams(spec, cell).dump();
}

// Per-thread histograms of a cell, merged after the loop.
struct CellHistograms {
  LogHistogram upper, lower;
};

void RunOneTrial(const SweepSpec& spec,
                 const std::vector<json>& cell_documents,
                 long long index,
                 std::unique_ptr<TrialWorkspace>* workspace,
                 SweepTrialRecord* record,
                 CellHistograms* histograms) {
  const long long cell = index / spec.trials;
  const uint64_t k = static_cast<uint64_t>(index % spec.trials);
  try {
    json doc = cell_documents[static_cast<size_t>(cell)];
    Scenario scenario;
    try {
      ApplyDraws(spec, CellCoordinates(spec, cell), DrawValues(spec, k), &doc, nullptr);
      scenario = ScenarioFromJson(doc, spec.source);
    } catch (const InputError& e) {
      record->status = TrialStatus::kInvalid;
      record->error = e.json_path().empty() ? e.message() : e.json_path() + ": " + e.message();
      return;
    }
    if (!*workspace) *workspace = std::make_unique<TrialWorkspace>();
    TrialOptions options;
    options.seed = spec.seed;
    options.trial_index = k;
    options.record_trace = false;
    const TrialResult result = RunTrial(scenario, options, workspace->get());
    record->metrics = result.metrics;
    const auto totals = [](const LayerSolveRecord& r) {
      LayerTotals t;
      t.solves = static_cast<long long>(r.solve_us.size());
      t.iterations = r.iterations;
      t.failures = r.failures;
      t.not_converged = r.not_converged;
      return t;
    };
    record->upper = totals(result.upper);
    record->lower = totals(result.lower);
    for (double us : result.upper.solve_us) histograms->upper.Add(us);
    for (double us : result.lower.solve_us) histograms->lower.Add(us);
    record->status = TrialStatus::kCompleted;
  } catch (const std::exception& e) {
    record->status = TrialStatus::kFailed;
    record->error = e.what();
    workspace->reset();  // its solvers may be in any state now
  } catch (...) {
    record->status = TrialStatus::kFailed;
    record->error = "unknown exception";
    workspace->reset();
  }
}

}  // namespace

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
  // ReadJsonFile reports missing files, syntax errors and duplicate keys; the
  // second parse keeps the key order, which the cell order and the draw
  // substreams depend on.
  ReadJsonFile(file);
  std::ifstream in(file, std::ios::binary);
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const ordered_json doc = ordered_json::parse(text);
  const std::filesystem::path path = std::filesystem::absolute(file).lexically_normal();
  SweepSpec spec = SweepFromJson(doc, file, path.parent_path().string());
  spec.file_path = path.string();
  return spec;
}

long long CellCount(const SweepSpec& spec) {
  long long cells = 1;
  for (const GridAxis& axis : spec.grid) cells *= static_cast<long long>(axis.values.size());
  return cells;
}

long long TotalTrials(const SweepSpec& spec) { return CellCount(spec) * spec.trials; }

json CellParams(const SweepSpec& spec, long long cell) {
  const std::vector<size_t> coordinates = CellCoordinates(spec, cell);
  json params = json::object();
  for (size_t a = 0; a < spec.grid.size(); ++a) {
    params[spec.grid[a].path] = spec.grid[a].values[coordinates[a]];
  }
  return params;
}

json CellDocument(const SweepSpec& spec, long long cell) {
  const std::vector<size_t> coordinates = CellCoordinates(spec, cell);
  json doc = spec.base;
  for (size_t a = 0; a < spec.grid.size(); ++a) {
    Apply(&doc, spec.grid[a].path, spec.grid[a].values[coordinates[a]], spec.source,
          Index(Key("grid", spec.grid[a].path), coordinates[a]));
  }
  return doc;
}

std::vector<json> DrawValues(const SweepSpec& spec, uint64_t trial) {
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
      case DrawKind::kEdges:
        values.push_back(d.choices[static_cast<size_t>(
            rng.UniformInt(0, static_cast<int64_t>(d.choices.size()) - 1))]);
        break;
    }
  }
  return values;
}

TrialDocument MakeTrialDocument(const SweepSpec& spec, long long cell, uint64_t trial) {
  TrialDocument out;
  out.scenario = CellDocument(spec, cell);
  const std::vector<json> draws = DrawValues(spec, trial);
  for (size_t i = 0; i < spec.random.size(); ++i) out.draws[spec.random[i].path] = draws[i];
  ApplyDraws(spec, CellCoordinates(spec, cell), draws, &out.scenario, &out.not_applied);
  return out;
}

void ValidateSweep(const SweepSpec& spec) {
  const long long cells = CellCount(spec);
  // Checked again here for a trial count set after parsing (--trials).
  if (spec.trials < 1 || spec.trials > kMaxTrialsPerCell || cells * spec.trials > kMaxTotalTrials) {
    throw InputError(spec.source, "trials",
                     std::to_string(cells) + " cells x " + std::to_string(spec.trials) +
                         " trials is outside [1, " + std::to_string(kMaxTotalTrials) + "]");
  }
  for (long long cell = 0; cell < cells; ++cell) {
    const std::vector<size_t> coordinates = CellCoordinates(spec, cell);
    const json cell_doc = CellDocument(spec, cell);
    const auto with_draws = [&](size_t probed, const json& probe_value,
                                const std::string& location) {
      json doc = cell_doc;
      for (size_t i = 0; i < spec.random.size(); ++i) {
        const DrawSpec& d = spec.random[i];
        if (!DrawApplies(spec, coordinates, d)) continue;
        Apply(&doc, d.path, i == probed ? probe_value : TypicalValue(d), spec.source,
              i == probed ? location : Key("random", d.path));
      }
      return doc;
    };
    // The cell with every draw at its typical value.
    try {
      ScenarioFromJson(with_draws(spec.random.size(), nullptr, ""), "scenario");
    } catch (const InputError& e) {
      throw InputError(spec.source, Blame(spec, coordinates, e.json_path()),
                       "in " + CellLabel(spec, cell) + " the scenario is invalid: " +
                           (e.json_path().empty() ? "" : e.json_path() + ": ") + e.message());
    }
    // Each draw at its bounds or choices, the others typical.
    for (size_t i = 0; i < spec.random.size(); ++i) {
      if (!DrawApplies(spec, coordinates, spec.random[i])) continue;
      for (const auto& [value, location] : ProbeValues(spec.random[i])) {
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

const char* ToString(TrialStatus s) {
  switch (s) {
    case TrialStatus::kNotRun:
      return "not_run";
    case TrialStatus::kCompleted:
      return "completed";
    case TrialStatus::kInvalid:
      return "invalid";
    case TrialStatus::kFailed:
      return "failed";
  }
  return "?";
}

SweepResult RunSweep(const SweepSpec& spec, const SweepRunOptions& options) {
  SweepResult result;
  result.cells = CellCount(spec);
  result.trials_per_cell = spec.trials;
  const long long total = result.cells * spec.trials;
  result.trials.resize(static_cast<size_t>(total));

  std::vector<long long> order = options.only;
  if (order.empty()) {
    order.resize(static_cast<size_t>(total));
    std::iota(order.begin(), order.end(), 0LL);
  }
  for (long long index : order) {
    if (index < 0 || index >= total) {
      throw std::invalid_argument("RunSweep: trial index " + std::to_string(index) +
                                  " outside [0, " + std::to_string(total) + ")");
    }
  }
  // Cell documents once, shared read-only by the threads.
  std::vector<json> cell_documents;
  cell_documents.reserve(static_cast<size_t>(result.cells));
  for (long long cell = 0; cell < result.cells; ++cell) {
    cell_documents.push_back(CellDocument(spec, cell));
  }

  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  // Histograms per (thread, cell): no sharing inside the loop; merging is an
  // integer addition, so the counts do not depend on which thread ran what.
  std::vector<CellHistograms> histograms(static_cast<size_t>(threads) *
                                         static_cast<size_t>(result.cells));
  ProgressReporter progress(static_cast<long long>(order.size()), options.progress);
  const long long n = static_cast<long long>(order.size());
  int used_threads = 1;
  const auto start = std::chrono::steady_clock::now();
#pragma omp parallel num_threads(threads)
  {
#pragma omp single
    used_threads = omp_get_num_threads();
    // Created lazily inside the trial's try block, so that a failure to
    // build one is a failed trial and not an exception leaving the region.
    std::unique_ptr<TrialWorkspace> workspace;
    const size_t thread = static_cast<size_t>(omp_get_thread_num());
#pragma omp for schedule(dynamic, 1)
    for (long long i = 0; i < n; ++i) {
      const long long index = order[static_cast<size_t>(i)];
      const size_t cell = static_cast<size_t>(index / spec.trials);
      RunOneTrial(spec, cell_documents, index, &workspace,
                  &result.trials[static_cast<size_t>(index)],
                  &histograms[thread * static_cast<size_t>(result.cells) + cell]);
      progress.Done();
    }
  }
  result.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  progress.Finish();
  result.threads = used_threads;
  result.trials_run = n;
  result.upper_solve_us.resize(static_cast<size_t>(result.cells));
  result.lower_solve_us.resize(static_cast<size_t>(result.cells));
  for (size_t t = 0; t < static_cast<size_t>(threads); ++t) {
    for (size_t c = 0; c < static_cast<size_t>(result.cells); ++c) {
      const CellHistograms& h = histograms[t * static_cast<size_t>(result.cells) + c];
      result.upper_solve_us[c].Merge(h.upper);
      result.lower_solve_us[c].Merge(h.lower);
    }
  }
  return result;
}

json CellSummaryJson(const SweepSpec& spec, const SweepResult& result, long long cell) {
  long long completed = 0, invalid = 0, failed = 0, successes = 0, diverged = 0;
  long long faults = 0, pv_faults = 0, detected = 0, pv_trials = 0, false_alarm_trials = 0;
  long long recovered = 0;
  std::vector<double> delays, recoveries, peak, final_error, rms;
  LayerTotals upper, lower;
  json errors = json::array();
  for (int k = 0; k < result.trials_per_cell; ++k) {
    const SweepTrialRecord& r =
        result.trials[static_cast<size_t>(cell * result.trials_per_cell + k)];
    if (r.status == TrialStatus::kNotRun) continue;
    if (r.status != TrialStatus::kCompleted) {
      (r.status == TrialStatus::kInvalid ? invalid : failed) += 1;
      // The first few are enough to see what went wrong; trials.jsonl has all.
      if (errors.size() < 10) {
        errors.push_back({{"trial", k}, {"status", ToString(r.status)}, {"message", r.error}});
      }
      continue;
    }
    ++completed;
    const TrialMetrics& m = r.metrics;
    successes += m.success ? 1 : 0;
    diverged += m.diverged ? 1 : 0;
    if (m.post_verification) {
      ++pv_trials;
      false_alarm_trials += m.false_alarms > 0 ? 1 : 0;
    }
    for (const FaultMetrics& f : m.faults) {
      if (!f.in_run) continue;  // starts after the last step: never injected
      ++faults;
      if (m.post_verification) {
        ++pv_faults;
        if (f.detected) {
          ++detected;
          if (f.detection_delay) delays.push_back(*f.detection_delay);
        }
      }
      if (f.recovery_steps) {
        ++recovered;
        recoveries.push_back(*f.recovery_steps);
      }
    }
    if (m.peak_formation_error) peak.push_back(*m.peak_formation_error);
    final_error.push_back(m.final_formation_error);
    rms.push_back(m.rms_formation_error);
    for (auto [total, part] : {std::pair{&upper, &r.upper}, std::pair{&lower, &r.lower}}) {
      total->solves += part->solves;
      total->iterations += part->iterations;
      total->failures += part->failures;
      total->not_converged += part->not_converged;
    }
  }

  // Detection counts only mean something for trials that run
  // post-verification (SPEC §11); without any, they are null.
  const bool pv = pv_trials > 0;
  json detection = {
      {"faults", faults},
      {"detected", pv ? json(detected) : json(nullptr)},
      {"rate", pv ? Rate(detected, pv_faults) : json(nullptr)},
      {"ci95", pv ? RateInterval(detected, pv_faults) : json(nullptr)},
      {"delay_steps", pv ? Stats(delays) : Stats({})},
      {"false_alarm_trials", pv ? json(false_alarm_trials) : json(nullptr)},
      {"false_alarm_rate", pv ? Rate(false_alarm_trials, pv_trials) : json(nullptr)},
      {"false_alarm_ci95", pv ? RateInterval(false_alarm_trials, pv_trials) : json(nullptr)}};
  json recovery = Stats(recoveries);
  recovery["recovered"] = recovered;
  const auto solver = [](const LayerTotals& t) {
    return json{{"failures", t.failures},
                {"not_converged", t.not_converged},
                {"mean_iterations", t.solves > 0 ? Number(static_cast<double>(t.iterations) /
                                                          static_cast<double>(t.solves))
                                                 : json(nullptr)}};
  };
  json out = {{"params", CellParams(spec, cell)},
              // The denominator of every per-trial rate: the trials that ran to the
              // end. Invalid and failed trials are counted beside it.
              {"trials", completed},
              {"invalid_trials", invalid},
              {"failed_trials", failed},
              {"success",
               {{"count", successes},
                {"rate", Rate(successes, completed)},
                {"ci95", RateInterval(successes, completed)}}},
              {"detection", detection},
              {"recovery_steps", recovery},
              {"formation_error",
               {{"peak", Stats(peak)}, {"final", Stats(final_error)}, {"rms", Stats(rms)}}},
              {"solve_time_us",
               {{"upper", HistogramJson(result.upper_solve_us[static_cast<size_t>(cell)])},
                {"lower", HistogramJson(result.lower_solve_us[static_cast<size_t>(cell)])}}},
              {"solver", {{"upper", solver(upper)}, {"lower", solver(lower)}}},
              {"diverged", diverged}};
  if (!errors.empty()) out["errors"] = errors;
  return out;
}

json SweepSummaryJson(const SweepSpec& spec, const SweepResult& result) {
  json cells = json::array();
  for (long long c = 0; c < result.cells; ++c) cells.push_back(CellSummaryJson(spec, result, c));

  json summary = {{"schema", "usvdmpc.summary/1"},
                  {"meta",
                   {{"version", ProjectVersion()},
                    {"git_commit", GitCommit()},
                    {"compiler", CompilerId()},
                    {"build_type", BuildType()},
                    {"ceres_version", CeresVersion()},
                    {"eigen_version", EigenVersion()},
                    {"threads", result.threads},
                    {"trials", result.trials_run},
                    {"wall_seconds", Number(result.wall_seconds)},
                    {"trials_per_second",
                     Number(result.wall_seconds > 0
                                ? static_cast<double>(result.trials_run) / result.wall_seconds
                                : std::nan(""))},
                    {"seed", spec.seed}}},
                  {"sweep", spec.as_given},
                  {"cells", cells}};

  // ROC (detection rate against false-alarm rate as σ moves) when pv.sigma
  // is a grid key: one curve per combination of the other grid keys, its
  // points in the grid's σ order.
  const auto sigma_axis = std::find_if(spec.grid.begin(), spec.grid.end(),
                                       [](const GridAxis& a) { return a.path == "pv.sigma"; });
  if (sigma_axis != spec.grid.end()) {
    std::vector<std::string> curve_keys;
    std::map<std::string, json> curves;
    for (long long c = 0; c < result.cells; ++c) {
      json others = CellParams(spec, c);
      const json sigma = others["pv.sigma"];
      others.erase("pv.sigma");
      const std::string key = others.dump();
      if (!curves.count(key)) {
        curve_keys.push_back(key);
        curves[key] = {{"params", others}, {"points", json::array()}};
      }
      const json& cell = cells[static_cast<size_t>(c)];
      const json& d = cell["detection"];
      curves[key]["points"].push_back({{"sigma", sigma},
                                       {"cell", c},
                                       {"faults", d["faults"]},
                                       {"detected", d["detected"]},
                                       {"detection_rate", d["rate"]},
                                       {"detection_ci95", d["ci95"]},
                                       {"trials", cell["trials"]},
                                       {"false_alarm_trials", d["false_alarm_trials"]},
                                       {"false_alarm_rate", d["false_alarm_rate"]},
                                       {"false_alarm_ci95", d["false_alarm_ci95"]}});
    }
    json roc = json::array();
    for (const std::string& key : curve_keys) roc.push_back(curves[key]);
    summary["roc"] = roc;
  }
  return summary;
}

ordered_json TrialLineJson(const SweepSpec& spec, const SweepResult& result, long long index) {
  const long long cell = index / result.trials_per_cell;
  const uint64_t k = static_cast<uint64_t>(index % result.trials_per_cell);
  const SweepTrialRecord& r = result.trials[static_cast<size_t>(index)];
  const TrialDocument doc = MakeTrialDocument(spec, cell, k);
  ordered_json line;
  line["schema"] = "usvdmpc.trial/1";
  line["sweep"] = spec.file_path.empty() ? ordered_json(nullptr) : ordered_json(spec.file_path);
  line["cell"] = cell;
  line["params"] = ordered_json(CellParams(spec, cell));
  line["trial"] = k;
  line["seed"] = spec.seed;
  line["draws"] = ordered_json(doc.draws);
  if (!doc.not_applied.empty()) line["draws_not_applied"] = doc.not_applied;
  line["status"] = ToString(r.status);
  if (!r.error.empty()) line["error"] = r.error;
  if (r.status == TrialStatus::kCompleted) {
    line["metrics"] = ordered_json(TrialMetricsJson(r.metrics));
    const auto layer = [](const LayerTotals& t) {
      return ordered_json{{"solves", t.solves},
                          {"iterations", t.iterations},
                          {"failures", t.failures},
                          {"not_converged", t.not_converged}};
    };
    line["solver"] = {{"upper", layer(r.upper)}, {"lower", layer(r.lower)}};
  } else {
    line["metrics"] = nullptr;
  }
  line["scenario"] = ordered_json(doc.scenario);
  return line;
}

void WriteTrialsJsonl(const std::string& file, const SweepSpec& spec, const SweepResult& result) {
  WriteFileAtomically(file, [&](std::ostream& out) {
    for (long long i = 0; i < static_cast<long long>(result.trials.size()); ++i) {
      if (result.trials[static_cast<size_t>(i)].status == TrialStatus::kNotRun) continue;
      out << TrialLineJson(spec, result, i).dump() << '\n';
    }
  });
}

namespace {

// "pv.sigma=0.5 faults=[{…}]": long values (a whole fault list) are cut, the
// JSON has them in full.
std::string ParamsText(const json& params) {
  std::string text;
  for (const auto& item : params.items()) {
    std::string value = item.value().dump();
    if (value.size() > 24) value = value.substr(0, 20) + "...";
    text += (text.empty() ? "" : " ") + item.key() + "=" + value;
  }
  return text.empty() ? "(no grid)" : text;
}

}  // namespace

std::string SweepSummaryText(const json& summary) {
  std::ostringstream text;
  const json& meta = summary["meta"];
  const auto percent = [](const json& rate) {
    if (rate.is_null()) return std::string("-");
    char buffer[16];
    std::snprintf(buffer, sizeof buffer, "%.1f%%", 100.0 * rate.get<double>());
    return std::string(buffer);
  };
  char line[256];
  std::snprintf(
      line, sizeof line, "%zu cells, %lld trials on %d threads in %.1f s (%.1f trials/s)\n",
      summary["cells"].size(), meta["trials"].get<long long>(), meta["threads"].get<int>(),
      meta["wall_seconds"].is_null() ? 0.0 : meta["wall_seconds"].get<double>(),
      meta["trials_per_second"].is_null() ? 0.0 : meta["trials_per_second"].get<double>());
  text << line;
  long long invalid = 0, failed = 0;
  size_t index = 0;
  for (const json& cell : summary["cells"]) {
    invalid += cell["invalid_trials"].get<long long>();
    failed += cell["failed_trials"].get<long long>();
    const json& d = cell["detection"];
    text << "  cell " << index++ << " " << ParamsText(cell["params"]) << ": success "
         << cell["success"]["count"].get<long long>() << "/" << cell["trials"].get<long long>()
         << " (" << percent(cell["success"]["rate"]) << "), detected " << percent(d["rate"])
         << ", false alarms " << percent(d["false_alarm_rate"]) << "\n";
  }
  if (invalid > 0) text << "  " << invalid << " trials had an invalid drawn scenario\n";
  if (failed > 0) text << "  WARNING: " << failed << " trials failed with an internal error\n";
  return text.str();
}

ReplayTrial LoadReplay(const std::string& file,
                       long long line,
                       const std::vector<std::string>& sets) {
  const std::string source = file + ":" + std::to_string(line);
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
  json record;
  try {
    record = json::parse(text);
  } catch (const json::parse_error& e) {
    throw InputError(source, "", std::string("malformed JSON: ") + e.what());
  }
  if (!record.is_object() || !record.contains("scenario") || !record["scenario"].is_object() ||
      !record.contains("seed") || !record["seed"].is_number_unsigned() ||
      !record.contains("trial") || !record["trial"].is_number_unsigned()) {
    throw InputError(source, "", "not a usvdmpc.trial/1 line (needs scenario, seed and trial)");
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

}  // namespace usvdmpc
