// usvdmpc search: the worst case of a box of scenario values for one
// robustness score, by NLopt (global, then local) and by random search at the
// same budget; the result, the worst case as a scenario file and a trials
// line, and the best score against evaluations.
#include "usvdmpc/search/search.h"

#include <chrono>
#include <cstdio>
#include <optional>
#include <stdexcept>

#include "common.h"
#include "usvdmpc/io/run_output.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/mc/evaluator.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc::cli {

const char* const kSearchUsage =
    "usage: usvdmpc search SEARCH.json --out RESULT.json [--set PATH=VALUE]... [--seed N]\n"
    "                      [--threads N] [--no-progress]\n"
    "  Searches the search file's box of scenario values for the point that drives its\n"
    "  objective (a robustness score: margin, stealth_margin, detection_delay; minimized\n"
    "  or maximized) to the extreme, with NLopt (a global method racing the combinations\n"
    "  of the choice keys, then a local one) and with random search at the same budget\n"
    "  of trials. Writes the usvdmpc.search/1 result and, beside it, RESULT.worst.json\n"
    "  (the worst case as a scenario file), RESULT.worst_trial.jsonl (its trials line:\n"
    "  usvdmpc run --replay RESULT.worst_trial.jsonl:1 reproduces its score) and\n"
    "  RESULT.history.jsonl (every evaluation with the best score so far, both methods).\n"
    "  --set changes the base scenario (pv.detector=cusum), --seed N the search's seed\n"
    "  (NLopt, random search and the trials' gusts and noise); the result records both.\n"
    "  The result does not depend on --threads (default: all cores).\n";

int Search(const std::vector<std::string>& args) {
  std::string search_file, out;
  SearchRunOptions options;
  std::vector<std::string> sets;
  std::optional<uint64_t> seed;
  bool progress = true;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (IsHelp(a)) {
      throw HelpRequested();
    } else if (a == "--out") {
      out = FlagValue(args, &i);
    } else if (a == "--threads") {
      options.threads = ThreadsFlag(FlagValue(args, &i));
    } else if (a == "--set") {
      sets.push_back(FlagValue(args, &i));
    } else if (a == "--seed") {
      seed = SeedFlag(FlagValue(args, &i));
    } else if (a == "--no-progress") {
      progress = false;
    } else if (!a.empty() && a[0] == '-') {
      throw UsageError("unknown option " + a);
    } else if (search_file.empty()) {
      search_file = a;
    } else {
      throw UsageError("unexpected argument " + a);
    }
  }
  if (search_file.empty()) throw UsageError("search needs a search file");
  if (out.empty()) throw UsageError("search needs --out FILE");
  if (out == "-") throw UsageError("--out needs a file name: the worst case is written beside it");
  SearchSpec spec = LoadSearch(search_file, sets);
  if (seed) {
    spec.seed = *seed;
    spec.seed_overridden = true;
  }
  ValidateSearch(spec);
  const SearchFiles files = SearchFilesFor(out);
  std::vector<std::string> inputs = {search_file};
  if (spec.base_source != spec.source) inputs.push_back(spec.base_source);
  CheckOutputFiles({files.result, files.scenario, files.trial, files.history}, inputs);

  options.progress = progress;
  const auto start = std::chrono::steady_clock::now();
  const SearchResult result = RunSearch(spec, options);

  // The worst case, re-run from its scenario document exactly as `run
  // --replay` will: the trials line carries what this gives.
  const WorstCase worst = FindWorstCase(spec, result);
  WorstCaseReplay replay;
  nlohmann::json worst_document;
  if (worst.evaluation) {
    worst_document = SearchPointDocument(spec, worst.evaluation->values);
    const Scenario scenario = ScenarioFromJson(worst_document, spec.source);
    TrialEvaluator evaluator;
    replay.record = evaluator.Evaluate(TrialPoint{0, worst.replication, spec.seed}, scenario);
    if (replay.record.status != TrialStatus::kCompleted) {
      throw std::runtime_error("the worst case's replay failed: " + replay.record.error);
    }
    replay.score = ScoreOf(replay.record.metrics.scores, spec.objective.score);
  }
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const nlohmann::json doc = SearchResultJson(spec, result, files, replay, wall);

  WriteFileAtomically(files.history, [&](std::ostream& os) {
    for (const nlohmann::ordered_json& line : SearchHistoryLines(spec, result)) {
      os << line.dump() << "\n";
    }
  });
  if (worst.evaluation) {
    WriteJsonAtomically(files.scenario, worst_document, 2);
    WriteFileAtomically(files.trial, [&](std::ostream& os) {
      os << SearchTrialLine(spec, worst_document, replay.record).dump() << "\n";
    });
  }
  WriteJsonAtomically(files.result, doc);
  std::fputs(SearchSummaryText(doc).c_str(), stdout);
  std::printf("  wrote %s, %s", files.result.c_str(), files.history.c_str());
  if (worst.evaluation) std::printf(", %s, %s", files.scenario.c_str(), files.trial.c_str());
  std::printf("\n");
  if (worst.evaluation && !doc["worst_case"]["reproduced"].get<bool>()) {
    std::fprintf(stderr, "usvdmpc: internal error: the worst case did not reproduce its score\n");
    return kExitInternal;
  }
  return 0;
}

}  // namespace usvdmpc::cli
