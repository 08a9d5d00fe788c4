// The outputs of a search (search.h): the usvdmpc.search/1 result, the
// history lines, the worst case's trials line and the terminal summary.
#include "usvdmpc/search/search.h"

#include <nlopt.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <utility>

#include "usvdmpc/io/run_output.h"
#include "usvdmpc/mc/meta.h"
#include "usvdmpc/mc/summary.h"
#include "search/search_internal.h"

namespace usvdmpc {

using nlohmann::json;
using nlohmann::ordered_json;

namespace {

json Number(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

json EvaluationJson(const SearchSpec& spec, const SearchEvaluation& ev) {
  json scores = json::array();
  for (double s : ev.scores) scores.push_back(Number(s));
  json out = {{"evaluation", ev.index}, {"phase", ev.phase},
              {"arm", ev.arm},          {"point", SearchPointJson(spec, ev.values)},
              {"valid", ev.valid},      {"score", Number(ev.value)},
              {"scores", scores}};
  if (!ev.error.empty()) out["error"] = ev.error;
  return out;
}

json MethodJson(const SearchSpec& spec, const SearchMethodResult& m) {
  const long long n = static_cast<long long>(m.evaluations.size());
  long long invalid = 0;
  for (const SearchEvaluation& ev : m.evaluations) invalid += ev.valid ? 0 : 1;
  return {{"evaluations", n},
          {"trials", n * spec.replications},
          {"invalid", invalid},
          {"callbacks", m.callbacks},
          {"cache_hits", m.cache_hits},
          {"wall_seconds", Number(m.wall_seconds)},
          {"best", m.best < 0 ? json(nullptr)
                              : EvaluationJson(spec, m.evaluations[static_cast<size_t>(m.best)])}};
}

}  // namespace

ordered_json SearchTrialLine(const SearchSpec& spec,
                             const json& scenario_document,
                             const TrialRecord& record) {
  SweepSpec one;
  one.source = spec.source;
  one.file_path = spec.file_path;
  one.base = scenario_document;
  one.base_source = spec.base_source;
  one.seed = spec.seed;
  one.trials = spec.replications;
  one.grids.emplace_back();
  TrialRecord r = record;
  r.cell = 0;
  return TrialLineJson(one, r);
}

SearchFiles SearchFilesFor(const std::string& result_file) {
  std::string stem = result_file;
  if (stem.size() > 5 && stem.compare(stem.size() - 5, 5, ".json") == 0) {
    stem.resize(stem.size() - 5);
  }
  SearchFiles f;
  f.result = result_file;
  f.scenario = stem + ".worst.json";
  f.trial = stem + ".worst_trial.jsonl";
  f.history = stem + ".history.jsonl";
  return f;
}

json SearchResultJson(const SearchSpec& spec,
                      const SearchResult& result,
                      const SearchFiles& files,
                      const WorstCaseReplay& replay,
                      double wall_seconds) {
  const auto base_name = [](const std::string& f) {
    return std::filesystem::path(f).filename().string();
  };
  json optimizer = MethodJson(spec, result.optimizer);
  optimizer["global"] = spec.optimizer.global;
  optimizer["local"] = spec.optimizer.local;
  optimizer["global_fraction"] = spec.optimizer.global_fraction;
  optimizer["local_arms"] = spec.optimizer.local_arms;
  optimizer["local_step"] = spec.optimizer.local_step;
  optimizer["phases"] = result.optimizer.phases;
  const json random = MethodJson(spec, result.random);

  json comparison = {{"winner", nullptr}, {"advantage", nullptr}};
  const bool have_opt = result.optimizer.best >= 0, have_rnd = result.random.best >= 0;
  if (have_opt && have_rnd) {
    const double a = result.optimizer.evaluations[static_cast<size_t>(result.optimizer.best)].value;
    const double b = result.random.evaluations[static_cast<size_t>(result.random.best)].value;
    comparison["winner"] = SearchBetter(spec.objective, a, b)   ? "optimizer"
                           : SearchBetter(spec.objective, b, a) ? "random"
                                                                : "tie";
    // Positive: the optimiser found the more extreme score.
    comparison["advantage"] = Number(spec.objective.sense == Sense::kMinimize ? b - a : a - b);
  } else if (have_opt || have_rnd) {
    comparison["winner"] = have_opt ? "optimizer" : "random";
  }

  const WorstCase w = FindWorstCase(spec, result);
  json worst = nullptr;
  if (w.evaluation) {
    worst = {
        {"method", w.method},
        {"evaluation", w.evaluation->index},
        {"score", Number(w.evaluation->value)},
        {"point", SearchPointJson(spec, w.evaluation->values)},
        {"replication", w.replication},
        {"trial_score", Number(w.evaluation->scores[static_cast<size_t>(w.replication)])},
        {"replayed_score", Number(replay.score)},
        {"reproduced", replay.score == w.evaluation->scores[static_cast<size_t>(w.replication)]},
        {"seed", spec.seed},
        {"scenario_file", base_name(files.scenario)},
        {"trial_file", base_name(files.trial)},
        {"metrics", TrialMetricsJson(replay.record.metrics)}};
  }
  json meta = MetaJson(result.threads, wall_seconds, spec.seed);
  meta["nlopt_version"] = NloptVersion();
  return {{"schema", kSearchSchema},
          {"meta", meta},
          {"search", spec.as_given},
          {"overrides",
           {{"set", spec.sets}, {"seed", spec.seed_overridden ? json(spec.seed) : json(nullptr)}}},
          {"base_scenario", spec.base},
          {"objective",
           {{"score", ToString(spec.objective.score)},
            {"sense", ToString(spec.objective.sense)},
            {"aggregate", ToString(spec.objective.aggregate)},
            {"replications", spec.replications}}},
          {"budget", {{"trials", spec.budget}, {"points", spec.points()}, {"arms", spec.arms()}}},
          {"optimizer", optimizer},
          {"random", random},
          {"comparison", comparison},
          {"worst_case", worst},
          {"history_file", base_name(files.history)}};
}

std::vector<ordered_json> SearchHistoryLines(const SearchSpec& spec, const SearchResult& result) {
  std::vector<ordered_json> lines;
  for (const auto& [name, method] :
       {std::pair<const char*, const SearchMethodResult*>{"optimizer", &result.optimizer},
        std::pair<const char*, const SearchMethodResult*>{"random", &result.random}}) {
    for (const SearchEvaluation& ev : method->evaluations) {
      const SearchEvaluation& best = method->evaluations[static_cast<size_t>(ev.best)];
      ordered_json line;
      line["schema"] = kSearchHistorySchema;
      line["method"] = name;
      line["evaluation"] = ev.index;
      line["trials"] = (ev.index + 1) * spec.replications;
      line["phase"] = ev.phase;
      line["arm"] = ev.arm;
      line["point"] = ordered_json(SearchPointJson(spec, ev.values));
      line["valid"] = ev.valid;
      if (!ev.error.empty()) line["error"] = ev.error;
      line["score"] = ordered_json(Number(ev.value));
      ordered_json scores = ordered_json::array();
      for (double s : ev.scores) scores.push_back(ordered_json(Number(s)));
      line["scores"] = scores;
      line["best_score"] = ordered_json(best.valid ? Number(best.value) : json(nullptr));
      line["best_evaluation"] = best.valid ? ordered_json(ev.best) : ordered_json(nullptr);
      lines.push_back(std::move(line));
    }
  }
  return lines;
}

std::string SearchSummaryText(const json& r) {
  std::ostringstream text;
  char line[512];
  const json& o = r["objective"];
  std::snprintf(line, sizeof line,
                "search: %s %s (%s of %d replication(s)); %lld trials per method\n",
                o["sense"].get<std::string>().c_str(), o["score"].get<std::string>().c_str(),
                o["aggregate"].get<std::string>().c_str(), o["replications"].get<int>(),
                r["budget"]["trials"].get<long long>());
  text << line;
  for (const char* name : {"optimizer", "random"}) {
    const json& m = r[name];
    std::string best = "no valid point";
    if (!m["best"].is_null()) {
      best = "best " +
             (m["best"]["score"].is_null() ? std::string("null") : m["best"]["score"].dump()) +
             " at " + m["best"]["point"].dump();
    }
    std::snprintf(line, sizeof line, "  %-9s %lld points (%lld cached), %.1f s: %s\n", name,
                  m["evaluations"].get<long long>(), m["cache_hits"].get<long long>(),
                  m["wall_seconds"].is_null() ? 0.0 : m["wall_seconds"].get<double>(),
                  best.c_str());
    text << line;
  }
  const json& c = r["comparison"];
  if (!c["winner"].is_null()) {
    text << "  winner: " << c["winner"].get<std::string>();
    if (!c["advantage"].is_null()) text << " (advantage " << c["advantage"].dump() << ")";
    text << "\n";
  }
  const json& w = r["worst_case"];
  if (!w.is_null()) {
    text << "  worst case (" << w["method"].get<std::string>() << "): replication "
         << w["replication"].get<int>() << " score " << w["trial_score"].dump() << ", replayed "
         << w["replayed_score"].dump() << (w["reproduced"].get<bool>() ? "" : " -- NOT REPRODUCED")
         << "\n";
  }
  return text.str();
}

std::string NloptVersion() {
  int major = 0, minor = 0, bugfix = 0;
  nlopt_version(&major, &minor, &bugfix);
  return std::to_string(major) + "." + std::to_string(minor) + "." + std::to_string(bugfix);
}

}  // namespace usvdmpc
