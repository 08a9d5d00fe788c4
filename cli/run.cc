// usvdmpc run: one trial of a scenario (or of a sweep, replayed from its
// trials.jsonl line), a short summary and, with --out, usvdmpc.run/2.
#include <cstdio>
#include <iostream>

#include "common.h"
#include "usvdmpc/io/run_output.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"
#include "usvdmpc/mc/sweep.h"

namespace usvdmpc::cli {

const char* const kRunUsage =
    "usage: usvdmpc run SCENARIO.json [--out FILE] [--set PATH=VALUE]... [--seed N] [--quiet]\n"
    "       usvdmpc run --replay TRIALS.jsonl:LINE [--out FILE] [--set PATH=VALUE]... [--quiet]\n"
    "  Simulates one trial and prints its metrics. --out FILE writes the usvdmpc.run/2\n"
    "  document (--out - to standard output); --set overrides a scenario value by its\n"
    "  path (pv.sigma=0.2, algorithm=decentralized, faults[0].start=20); --seed N seeds\n"
    "  the gusts and link noise (default 0); --replay re-runs line LINE (1-based) of a\n"
    "  sweep's trials.jsonl exactly, seed and trial index included.\n";

int Run(const std::vector<std::string>& args) {
  std::string scenario_file, out, replay;
  std::vector<std::string> sets;
  TrialOptions options;
  bool quiet = false, seed_given = false;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (IsHelp(a)) {
      throw HelpRequested();
    } else if (a == "--replay") {
      replay = FlagValue(args, &i);
    } else if (a == "--out") {
      out = FlagValue(args, &i);
    } else if (a == "--set") {
      sets.push_back(FlagValue(args, &i));
    } else if (a == "--seed") {
      options.seed = SeedFlag(FlagValue(args, &i));
      seed_given = true;
    } else if (a == "--quiet") {
      quiet = true;
    } else if (!a.empty() && a[0] == '-') {
      throw UsageError("unknown option " + a);
    } else if (scenario_file.empty()) {
      scenario_file = a;
    } else {
      throw UsageError("unexpected argument " + a);
    }
  }
  Scenario scenario;
  std::string input;
  if (!replay.empty()) {
    // TRIALS.jsonl:LINE re-runs one trial of a sweep from the line alone: its
    // scenario document, seed and trial index.
    if (!scenario_file.empty()) throw UsageError("--replay takes no scenario file");
    if (seed_given) throw UsageError("--replay takes the seed from the trials line");
    const size_t colon = replay.rfind(':');
    if (colon == std::string::npos) throw UsageError("--replay needs FILE:LINE");
    const long long line = PositiveFlag("--replay LINE", replay.substr(colon + 1));
    input = replay.substr(0, colon);
    CheckOutputFiles({out}, {input});
    ReplayTrial trial = LoadReplay(input, line, sets);
    scenario = std::move(trial.scenario);
    options = trial.options;
  } else {
    if (scenario_file.empty()) throw UsageError("run needs a scenario file");
    input = scenario_file;
    CheckOutputFiles({out}, {input});
    scenario = LoadScenario(scenario_file, sets);
  }
  for (const std::string& w : ScenarioWarnings(scenario)) {
    std::fprintf(stderr, "usvdmpc: warning: %s: %s\n", input.c_str(), w.c_str());
  }
  TrialWorkspace workspace;
  const TrialResult result = RunTrial(scenario, options, &workspace);
  if (!out.empty()) {
    const nlohmann::json doc = RunToJson(scenario, options, result);
    if (out == "-") {
      std::cout << doc.dump(1) << "\n";
    } else {
      WriteJsonAtomically(out, doc);
    }
  }
  if (!quiet) {
    std::fputs(RunSummaryText(scenario, result).c_str(), out == "-" ? stderr : stdout);
    if (!out.empty() && out != "-") std::printf("  wrote %s\n", out.c_str());
  }
  return 0;
}

}  // namespace usvdmpc::cli
