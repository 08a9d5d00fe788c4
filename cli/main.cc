// usvdmpc: the command-line front end (SPEC §14). Thin: parses arguments and
// calls the library.
#include <cstdio>
#include <cstring>
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "usvdmpc/run_output.h"
#include "usvdmpc/scenario_io.h"
#include "usvdmpc/simulation.h"

namespace {

constexpr int kExitInternal = 1;
constexpr int kExitBadInput = 2;

const char* kUsage =
    "usage:\n"
    "  usvdmpc run SCENARIO.json [--out FILE] [--set PATH=VALUE]... [--seed N] [--quiet]\n"
    "  usvdmpc validate FILE.json\n"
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

int Run(const std::vector<std::string>& args) {
  std::string scenario_file, out;
  std::vector<std::string> sets;
  usvdmpc::TrialOptions options;
  bool quiet = false;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--out") {
      out = FlagValue(args, &i);
    } else if (a == "--set") {
      sets.push_back(FlagValue(args, &i));
    } else if (a == "--seed") {
      const std::string v = FlagValue(args, &i);
      try {
        size_t used = 0;
        options.seed = std::stoull(v, &used);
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
  if (scenario_file.empty()) throw UsageError("run needs a scenario file");
  const usvdmpc::Scenario scenario = usvdmpc::LoadScenario(scenario_file, sets);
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

int Validate(const std::vector<std::string>& args) {
  if (args.size() != 1) throw UsageError("validate takes exactly one file");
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
