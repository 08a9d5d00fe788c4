// The search file (search.h): its parser, the box and the points' scenario
// documents, and the validation before any trial.
#include "usvdmpc/search/search.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <utility>

#include "search/search_internal.h"
#include "usvdmpc/io/scenario_io.h"

namespace usvdmpc {

using nlohmann::json;
using nlohmann::ordered_json;

namespace internal {

bool IsChoice(const DrawSpec& d) {
  return d.kind == DrawKind::kChoice || d.kind == DrawKind::kEdges;
}

json ValueAt(const DrawSpec& d, double u) {
  u = std::clamp(u, 0.0, 1.0);
  if (d.kind == DrawKind::kUniform) return d.a + u * (d.b - d.a);
  // uniform_int: hi - lo + 1 equal cells of [0, 1]. The count is computed in
  // long double so that no int64 bounds overflow.
  const long double count = static_cast<long double>(d.hi) - static_cast<long double>(d.lo) + 1.0L;
  long double cell = std::floor(static_cast<long double>(u) * count);
  if (cell > count - 1.0L) cell = count - 1.0L;
  const long double x = static_cast<long double>(d.lo) + cell;
  return static_cast<int64_t>(
      std::clamp(x, static_cast<long double>(d.lo), static_cast<long double>(d.hi)));
}

}  // namespace internal

namespace {

using internal::IsChoice;
using internal::ValueAt;

const char* const kSearchKeys[] = {"scenario",  "box",          "objective",
                                   "budget",    "replications", "seed",
                                   "optimizer", "name",         "description"};

// box["faults[0].start"]: the scenario path is quoted because it has dots itself.
std::string BoxKey(const std::string& path) { return "box[" + json(path).dump() + "]"; }
std::string Index(const std::string& path, size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

class SearchParser {
 public:
  SearchParser(std::string source, std::string base_dir, std::vector<std::string> sets)
      : source_(std::move(source)), base_dir_(std::move(base_dir)), sets_(std::move(sets)) {}

  SearchSpec Parse(const ordered_json& doc) {
    if (!doc.is_object()) Fail("", "a search must be a JSON object");
    for (const auto& item : doc.items()) {
      if (std::find(std::begin(kSearchKeys), std::end(kSearchKeys), item.key()) ==
          std::end(kSearchKeys)) {
        Fail(item.key(),
             "unknown key (a search has scenario, box, objective, budget, replications, seed, "
             "optimizer, name, description)");
      }
    }
    for (const char* required : {"scenario", "box", "objective", "budget", "seed"}) {
      if (!doc.contains(required)) Fail(required, "required");
    }
    SearchSpec spec;
    spec.source = source_;
    spec.as_given = json(doc);
    if (doc.contains("name")) spec.name = String(doc["name"], "name");
    if (doc.contains("description")) spec.description = String(doc["description"], "description");
    spec.seed = Seed(doc["seed"]);
    ParseBaseScenario(doc["scenario"], source_, base_dir_, &spec.base, &spec.base_source);
    for (const std::string& set : sets_) {
      const auto [path, value] = ParseSetArgument(set);
      SetScenarioPath(&spec.base, path, value, "--set");
    }
    spec.sets = sets_;
    ParseBox(doc["box"], &spec);
    ParseObjective(doc["objective"], &spec.objective);
    spec.budget = IntegerIn(doc["budget"], "budget", 1, kMaxSearchBudget);
    if (doc.contains("replications")) {
      spec.replications =
          static_cast<int>(IntegerIn(doc["replications"], "replications", 1, kMaxReplications));
    }
    if (spec.replications > spec.budget) {
      Fail("replications", "more replications (" + std::to_string(spec.replications) +
                               ") than the budget of trials (" + std::to_string(spec.budget) + ")");
    }
    if (doc.contains("optimizer")) ParseOptimizer(doc["optimizer"], &spec.optimizer);
    const long long arms = spec.arms();
    if (arms > kMaxArms) {
      Fail("box", "the choice keys make " + std::to_string(arms) + " combinations, more than the " +
                      std::to_string(kMaxArms) + " a search enumerates");
    }
    if (spec.points() < 2 * arms) {
      Fail("budget", "budget / replications = " + std::to_string(spec.points()) +
                         " points cannot try each of the " + std::to_string(arms) +
                         " combinations of the choice keys twice (need at least " +
                         std::to_string(2 * arms * spec.replications) + " trials)");
    }
    return spec;
  }

 private:
  [[noreturn]] void Fail(const std::string& path, const std::string& message) const {
    throw InputError(source_, path, message);
  }

  std::string String(const ordered_json& v, const std::string& path) const {
    if (!v.is_string()) Fail(path, "must be a string, got " + v.dump());
    return v.get<std::string>();
  }

  uint64_t Seed(const ordered_json& v) const {
    if (v.is_number_unsigned()) return v.get<uint64_t>();
    if (v.is_number_integer() && v.get<int64_t>() >= 0) return v.get<uint64_t>();
    Fail("seed", "must be a non-negative integer (64-bit), got " + v.dump());
  }

  long long IntegerIn(const ordered_json& v,
                      const std::string& path,
                      long long lo,
                      long long hi) const {
    if (!v.is_number_integer() || (v.is_number_unsigned() && v.get<uint64_t>() > uint64_t(hi)) ||
        v.get<int64_t>() < lo || v.get<int64_t>() > hi) {
      Fail(path, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                     "], got " + v.dump());
    }
    return v.get<int64_t>();
  }

  double NumberIn(
      const ordered_json& v, const std::string& path, double lo, double hi, bool open_lo) const {
    if (!v.is_number() || !std::isfinite(v.get<double>()) ||
        (open_lo ? !(v.get<double>() > lo) : !(v.get<double>() >= lo)) || v.get<double>() > hi) {
      char range[96];
      std::snprintf(range, sizeof range, "%s%g, %g]", open_lo ? "(" : "[", lo, hi);
      Fail(path, std::string("must be a number in ") + range + ", got " + v.dump());
    }
    return v.get<double>();
  }

  void ParseBox(const ordered_json& v, SearchSpec* spec) const {
    if (!v.is_object() || v.empty()) {
      Fail("box",
           "must be a non-empty object: scenario path -> {\"uniform\": [a, b]}, "
           "{\"uniform_int\": [a, b]}, {\"choice\": [...]} or {\"choice\": \"edges\"}");
    }
    for (const auto& item : v.items()) {
      const std::string location = BoxKey(item.key());
      std::string why;
      if (!IsValidScenarioPath(item.key(), &why)) {
        Fail(location, "unknown scenario path (" + why + ")");
      }
      for (const DrawSpec& other : spec->box) {
        // A key below another ("faults[0]" and "faults[0].start") would be
        // overwritten or overwrite it.
        const std::string& a = other.path;
        const std::string& b = item.key();
        const std::string& shorter = a.size() < b.size() ? a : b;
        const std::string& longer = a.size() < b.size() ? b : a;
        if (longer.compare(0, shorter.size(), shorter) == 0 &&
            (longer[shorter.size()] == '.' || longer[shorter.size()] == '[')) {
          Fail(location, "overlaps the box key " + json(other.path).dump());
        }
      }
      DrawSpec d = ParseDrawSpec(item.key(), location, item.value(), spec->base, source_);
      if (d.kind == DrawKind::kNormal) {
        Fail(location + ".normal",
             "a search box needs bounds: uniform, uniform_int or choice (a normal draw has none)");
      }
      spec->box.push_back(std::move(d));
    }
  }

  void ParseObjective(const ordered_json& v, SearchObjective* objective) const {
    if (!v.is_object()) {
      Fail("objective",
           "must be an object {\"score\": …, \"sense\": \"minimize\" | \"maximize\", "
           "\"aggregate\": \"mean\" | \"worst\"}");
    }
    for (const auto& item : v.items()) {
      if (item.key() != "score" && item.key() != "sense" && item.key() != "aggregate") {
        Fail("objective." + item.key(), "unknown key (objective has score, sense, aggregate)");
      }
    }
    std::string names;
    for (ScoreKind k : kAllScores) names += std::string(names.empty() ? "" : ", ") + ToString(k);
    if (!v.contains("score")) Fail("objective.score", "required: one of " + names);
    const std::string score = String(v["score"], "objective.score");
    const std::optional<ScoreKind> kind = ScoreKindFromString(score);
    if (!kind) Fail("objective.score", "unknown score \"" + score + "\" (expected " + names + ")");
    objective->score = *kind;
    if (!v.contains("sense")) Fail("objective.sense", "required: \"minimize\" or \"maximize\"");
    const std::string sense = String(v["sense"], "objective.sense");
    if (sense == "minimize") {
      objective->sense = Sense::kMinimize;
    } else if (sense == "maximize") {
      objective->sense = Sense::kMaximize;
    } else {
      Fail("objective.sense", "expected \"minimize\" or \"maximize\", got \"" + sense + "\"");
    }
    if (v.contains("aggregate")) {
      const std::string aggregate = String(v["aggregate"], "objective.aggregate");
      if (aggregate == "mean") {
        objective->aggregate = Aggregate::kMean;
      } else if (aggregate == "worst") {
        objective->aggregate = Aggregate::kWorst;
      } else {
        Fail("objective.aggregate", "expected \"mean\" or \"worst\", got \"" + aggregate + "\"");
      }
    }
  }

  void ParseOptimizer(const ordered_json& v, OptimizerSpec* o) const {
    if (!v.is_object()) Fail("optimizer", "must be an object");
    for (const auto& item : v.items()) {
      const std::string& k = item.key();
      const std::string at = "optimizer." + k;
      if (k == "global" || k == "local") {
        const std::string name = String(item.value(), at);
        const auto& list = k == "global" ? kGlobalAlgorithms : kLocalAlgorithms;
        std::string names;
        for (const char* n : list) names += std::string(names.empty() ? "" : ", ") + n;
        if (std::find_if(std::begin(list), std::end(list),
                         [&](const char* n) { return name == n; }) == std::end(list)) {
          Fail(at, "unknown algorithm \"" + name + "\" (expected " + names + ")");
        }
        (k == "global" ? o->global : o->local) = name;
      } else if (k == "global_fraction") {
        o->global_fraction = NumberIn(item.value(), at, 0.0, 1.0, true);
      } else if (k == "local_arms") {
        o->local_arms = static_cast<int>(IntegerIn(item.value(), at, 1, kMaxArms));
      } else if (k == "local_step") {
        o->local_step = NumberIn(item.value(), at, 0.0, 1.0, true);
      } else {
        Fail(at,
             "unknown key (optimizer has global, local, global_fraction, local_arms, "
             "local_step)");
      }
    }
  }

  std::string source_, base_dir_;
  std::vector<std::string> sets_;
};

}  // namespace

const char* ToString(Sense s) { return s == Sense::kMinimize ? "minimize" : "maximize"; }
const char* ToString(Aggregate a) { return a == Aggregate::kMean ? "mean" : "worst"; }

long long SearchSpec::arms() const {
  long long arms = 1;
  for (const DrawSpec& d : box) {
    if (!IsChoice(d)) continue;
    arms *= static_cast<long long>(d.choices.size());
    if (arms > kMaxArms) return arms;  // the parser refuses it
  }
  return arms;
}

bool LooksLikeSearch(const json& doc) {
  if (!doc.is_object()) return false;
  for (const char* key : {"box", "objective", "budget"}) {
    if (doc.contains(key)) return true;
  }
  return false;
}

SearchSpec SearchFromJson(const ordered_json& doc,
                          const std::string& source,
                          const std::string& base_dir,
                          const std::vector<std::string>& sets) {
  return SearchParser(source, base_dir, sets).Parse(doc);
}

SearchSpec LoadSearch(const std::string& file, const std::vector<std::string>& sets) {
  // ReadJsonFile reports missing files, syntax errors and duplicate keys; the
  // second parse keeps the box's key order.
  ReadJsonFile(file);
  std::ifstream in(file, std::ios::binary);
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const ordered_json doc = ordered_json::parse(text);
  const std::filesystem::path path = std::filesystem::absolute(file).lexically_normal();
  SearchSpec spec = SearchFromJson(doc, file, path.parent_path().string(), sets);
  spec.file_path = path.string();
  return spec;
}

json SearchPointDocument(const SearchSpec& spec, const std::vector<json>& values) {
  json doc = spec.base;
  for (size_t i = 0; i < spec.box.size(); ++i) {
    try {
      SetScenarioPath(&doc, spec.box[i].path, values[i], spec.source);
    } catch (const InputError& e) {
      throw InputError(spec.source, BoxKey(spec.box[i].path),
                       "cannot set " + spec.box[i].path + ": " + e.message());
    }
  }
  return doc;
}

json SearchPointJson(const SearchSpec& spec, const std::vector<json>& values) {
  json point = json::object();
  for (size_t i = 0; i < spec.box.size(); ++i) point[spec.box[i].path] = values[i];
  return point;
}

void ValidateSearch(const SearchSpec& spec) {
  // Every key at its midpoint (a choice at its first value), then each key at
  // each bound and choice with the others there.
  std::vector<json> typical;
  for (const DrawSpec& d : spec.box) {
    if (d.kind == DrawKind::kUniform) {
      typical.emplace_back(0.5 * d.a + 0.5 * d.b);
    } else if (d.kind == DrawKind::kUniformInt) {
      typical.push_back(ValueAt(d, 0.5));
    } else {
      typical.push_back(d.choices.front());
    }
  }
  // The box key that wrote at or above a scenario path, if any.
  const auto covering = [&](const std::string& scenario_path) -> const DrawSpec* {
    for (const DrawSpec& d : spec.box) {
      if (scenario_path.compare(0, d.path.size(), d.path) == 0 &&
          (scenario_path.size() == d.path.size() || scenario_path[d.path.size()] == '.' ||
           scenario_path[d.path.size()] == '[')) {
        return &d;
      }
    }
    return nullptr;
  };
  std::string with_sets;
  for (const std::string& set : spec.sets)
    with_sets += (with_sets.empty() ? " (after --set " : ", ") + set;
  if (!with_sets.empty()) with_sets += ")";
  const auto check = [&](const std::vector<json>& values, const std::string& location,
                         const std::string& what) {
    try {
      ScenarioFromJson(SearchPointDocument(spec, values), "scenario");
    } catch (const InputError& e) {
      const std::string problem = (e.json_path().empty() ? "" : e.json_path() + ": ") + e.message();
      // A problem outside every box key is the base scenario's, whatever
      // value the box takes.
      if (!e.json_path().empty() && !covering(e.json_path())) {
        throw InputError(spec.source, "scenario",
                         "the base scenario" + with_sets + " is invalid: " + problem);
      }
      throw InputError(spec.source, location, what + " makes the scenario invalid: " + problem);
    }
  };
  check(typical, "box", "the box at its midpoints");
  for (size_t i = 0; i < spec.box.size(); ++i) {
    const DrawSpec& d = spec.box[i];
    const std::string at = BoxKey(d.path) + "." + DrawKindName(d.kind);
    std::vector<std::pair<json, std::string>> probes;
    if (d.kind == DrawKind::kUniform) {
      probes = {{json(d.a), Index(at, 0)}, {json(d.b), Index(at, 1)}};
    } else if (d.kind == DrawKind::kUniformInt) {
      probes = {{json(d.lo), Index(at, 0)}, {json(d.hi), Index(at, 1)}};
    } else if (d.kind == DrawKind::kChoice) {
      for (size_t k = 0; k < d.choices.size(); ++k) probes.emplace_back(d.choices[k], Index(at, k));
    } else {
      for (const json& edge : d.choices)
        probes.emplace_back(edge, at + " (edge " + edge.dump() + ")");
    }
    for (const auto& [value, location] : probes) {
      std::vector<json> values = typical;
      values[i] = value;
      check(values, location, "the value " + value.dump());
    }
  }
}

}  // namespace usvdmpc
