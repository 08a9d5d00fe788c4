// usvdmpc: the command-line front end (SPEC §14). Thin: parses arguments and
// calls the library.
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "usvdmpc/progress.h"
#include "usvdmpc/run_output.h"
#include "usvdmpc/scenario_io.h"
#include "usvdmpc/simulation.h"
#include "usvdmpc/sweep.h"

namespace {

constexpr int kExitInternal = 1;
constexpr int kExitBadInput = 2;

const char* kUsage =
    "usage:\n"
    "  usvdmpc run SCENARIO.json [--out FILE] [--set PATH=VALUE]... [--seed N] [--quiet]\n"
    "  usvdmpc run --replay TRIALS.jsonl:LINE [--out FILE] [--set PATH=VALUE]... [--quiet]\n"
    "  usvdmpc sweep SWEEP.json --out FILE [--trials-out FILE.jsonl] [--threads N]\n"
    "                [--trials N] [--no-progress]\n"
    "  usvdmpc validate FILE.json      (a scenario or a sweep)\n"
    "\n"
    "Exit status: 0 success, 2 bad input, 1 internal failure.\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Returns the value after a flag, or throws UsageError.
std::string FlagValue(const std::vector<std::string>& args, size_t* i) {
  if (*i + 1 >= args.size()) throw UsageError(args[*i] + " needs a value");
  return args[++*i];
}

// A positive integer flag value (--threads, --trials), or UsageError.
long long PositiveFlag(const std::string& flag, const std::string& v) {
  try {
    size_t used = 0;
    const long long n = std::stoll(v, &used);
    if (used != v.size() || n < 1) throw std::invalid_argument(v);
    return n;
  } catch (const std::exception&) {
    throw UsageError(flag + " takes a positive integer, not '" + v + "'");
  }
}

int Run(const std::vector<std::string>& args) {
  std::string scenario_file, out, replay;
  std::vector<std::string> sets;
  usvdmpc::TrialOptions options;
  bool quiet = false, seed_given = false;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--replay") {
      replay = FlagValue(args, &i);
    } else if (a == "--out") {
      out = FlagValue(args, &i);
    } else if (a == "--set") {
      sets.push_back(FlagValue(args, &i));
    } else if (a == "--seed") {
      const std::string v = FlagValue(args, &i);
      try {
        size_t used = 0;
        options.seed = std::stoull(v, &used);
        seed_given = true;
        if (used != v.size()) throw std::invalid_argument(v);
      } catch (const std::exception&) {
        throw UsageError("--seed takes a non-negative integer, not '" + v + "'");
      }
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
  usvdmpc::Scenario scenario;
  if (!replay.empty()) {
    // TRIALS.jsonl:LINE re-runs one trial of a sweep from the line alone: its
    // scenario document, seed and trial index.
    if (!scenario_file.empty()) throw UsageError("--replay takes no scenario file");
    if (seed_given) throw UsageError("--replay takes the seed from the trials line");
    const size_t colon = replay.rfind(':');
    if (colon == std::string::npos) throw UsageError("--replay needs FILE:LINE");
    const long long line = PositiveFlag("--replay LINE", replay.substr(colon + 1));
    usvdmpc::ReplayTrial trial = usvdmpc::LoadReplay(replay.substr(0, colon), line, sets);
    scenario = std::move(trial.scenario);
    options = trial.options;
  } else {
    if (scenario_file.empty()) throw UsageError("run needs a scenario file");
    scenario = usvdmpc::LoadScenario(scenario_file, sets);
  }
  usvdmpc::TrialWorkspace workspace;
  const usvdmpc::TrialResult result = usvdmpc::RunTrial(scenario, options, &workspace);
  if (!out.empty()) {
    const nlohmann::json doc = usvdmpc::RunToJson(scenario, result);
    if (out == "-") {
      std::cout << doc.dump(1) << "\n";
    } else {
      usvdmpc::WriteJsonAtomically(out, doc);
    }
  }
  if (!quiet) {
    std::fputs(usvdmpc::RunSummaryText(scenario, result).c_str(), out == "-" ? stderr : stdout);
    if (!out.empty() && out != "-") std::printf("  wrote %s\n", out.c_str());
  }
  return 0;
}

int Sweep(const std::vector<std::string>& args) {
  std::string sweep_file, out, trials_out;
  usvdmpc::SweepRunOptions options;
  bool progress = true;
  long long trials_override = 0;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--out") {
      out = FlagValue(args, &i);
    } else if (a == "--trials-out") {
      trials_out = FlagValue(args, &i);
    } else if (a == "--threads") {
      options.threads = static_cast<int>(std::min(PositiveFlag(a, FlagValue(args, &i)), 1024LL));
    } else if (a == "--trials") {
      trials_override = PositiveFlag(a, FlagValue(args, &i));
    } else if (a == "--no-progress") {
      progress = false;
    } else if (!a.empty() && a[0] == '-') {
      throw UsageError("unknown option " + a);
    } else if (sweep_file.empty()) {
      sweep_file = a;
    } else {
      throw UsageError("unexpected argument " + a);
    }
  }
  if (sweep_file.empty()) throw UsageError("sweep needs a sweep file");
  if (out.empty()) throw UsageError("sweep needs --out FILE");
  if (trials_out == "-") throw UsageError("--trials-out needs a file name");
  // Output directories are checked now, not after an hour of trials.
  for (const std::string& file : {out, trials_out}) {
    if (file.empty() || file == "-") continue;
    const std::filesystem::path dir = std::filesystem::absolute(file).parent_path();
    if (!std::filesystem::is_directory(dir)) {
      throw usvdmpc::InputError(file, "", "no such directory " + dir.string());
    }
  }
  usvdmpc::SweepSpec spec = usvdmpc::LoadSweep(sweep_file);
  if (trials_override > 0) {
    spec.trials = static_cast<int>(std::min<long long>(trials_override, 10'000'000));
    spec.as_given["trials"] = spec.trials;  // the summary echoes what ran
  }
  usvdmpc::ValidateSweep(spec);
  options.progress = usvdmpc::ProgressReporter::ModeFor(progress, stderr);
  const usvdmpc::SweepResult result = usvdmpc::RunSweep(spec, options);
  const nlohmann::json summary = usvdmpc::SweepSummaryJson(spec, result);
  if (out == "-") {
    std::cout << summary.dump(1) << "\n";
  } else {
    usvdmpc::WriteJsonAtomically(out, summary);
  }
  if (!trials_out.empty()) usvdmpc::WriteTrialsJsonl(trials_out, spec, result);
  std::FILE* text = out == "-" ? stderr : stdout;
  std::fputs(usvdmpc::SweepSummaryText(summary).c_str(), text);
  if (out != "-") std::fprintf(text, "  wrote %s\n", out.c_str());
  if (!trials_out.empty()) std::fprintf(text, "  wrote %s\n", trials_out.c_str());
  return 0;
}

int Validate(const std::vector<std::string>& args) {
  if (args.size() != 1) throw UsageError("validate takes exactly one file");
  if (usvdmpc::LooksLikeSweep(usvdmpc::ReadJsonFile(args[0]))) {
    const usvdmpc::SweepSpec spec = usvdmpc::LoadSweep(args[0]);
    usvdmpc::ValidateSweep(spec);
    std::printf("%s: valid sweep '%s' (%lld cells x %d trials = %lld trials; %zu grid keys, "
                "%zu random keys)\n",
                args[0].c_str(), spec.name.c_str(), usvdmpc::CellCount(spec), spec.trials,
                usvdmpc::TotalTrials(spec), spec.grid.size(), spec.random.size());
    return 0;
  }
  const usvdmpc::Scenario s = usvdmpc::LoadScenario(args[0]);
  std::printf("%s: valid scenario '%s' (%d vessels, %d steps, %zu faults)\n", args[0].c_str(),
              s.name.c_str(), s.num_vessels(), s.steps, s.faults.size());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
    std::fputs(kUsage, args.empty() ? stderr : stdout);
    return args.empty() ? kExitBadInput : 0;
  }
  const std::string command = args[0];
  args.erase(args.begin());
  try {
    if (command == "run") return Run(args);
    if (command == "sweep") return Sweep(args);
    if (command == "validate") return Validate(args);
    throw UsageError("unknown command '" + command + "'");
  } catch (const usvdmpc::InputError& e) {
    std::fprintf(stderr, "usvdmpc: error: %s\n", e.what());
    return kExitBadInput;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "usvdmpc: %s\n%s", e.what(), kUsage);
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "usvdmpc: internal error: %s\n", e.what());
    return kExitInternal;
  }
}
