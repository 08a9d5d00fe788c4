// usvdmpc: the command-line front end (SPEC §14). Thin: each command's file
// parses its arguments and calls the library; this one dispatches and maps
// errors to exit statuses.
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include <glog/logging.h>

#include "common.h"
#include "usvdmpc/base/errors.h"

namespace {

const char* kUsage =
    "usage: usvdmpc COMMAND [ARGS]   (usvdmpc COMMAND --help for one command)\n"
    "  run SCENARIO.json        one trial of a scenario, or --replay a sweep trial\n"
    "  sweep SWEEP.json         a seeded, parallel Monte Carlo sweep\n"
    "  merge SUMMARY.json...    join the summaries (or trials files) of a sweep's shards\n"
    "  export FILE --csv OUT    a summary (one row per cell) or trials.jsonl (one row per\n"
    "                           trial) as a flat CSV table\n"
    "  search SEARCH.json       the worst case of a box of scenario values for a robustness\n"
    "                           score: NLopt against random search at the same budget\n"
    "  validate FILE.json       check a scenario, sweep or search file without running it\n"
    "\n"
    "Exit status: 0 success, 2 bad input, 1 internal failure.\n";

// Ceres logs through glog: uninitialised, glog prefixes every line with
// "Logging before InitGoogleLogging() is written to STDERR", and Ceres logs
// each failed solve at ERROR ("Terminating: Number of consecutive invalid
// steps ..."). A failed solve is counted and recorded as a solver_failure
// event, its fallback applied: those lines are noise, hundreds of them in a
// sweep. Only FATAL (a broken invariant, which aborts) is printed, and no
// log file is written.
void QuietSolverLogging(const char* program) {
  FLAGS_logtostderr = true;
  FLAGS_minloglevel = google::GLOG_FATAL;
  google::InitGoogleLogging(program);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace usvdmpc::cli;
  QuietSolverLogging(argc > 0 ? argv[0] : "usvdmpc");
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || IsHelp(args[0]) || args[0] == "help") {
    std::fputs(kUsage, args.empty() ? stderr : stdout);
    return args.empty() ? kExitBadInput : 0;
  }
  const std::string command = args[0];
  args.erase(args.begin());
  const char* usage = kUsage;
  try {
    if (command == "run") {
      usage = kRunUsage;
      return Run(args);
    }
    if (command == "sweep") {
      usage = kSweepUsage;
      return Sweep(args);
    }
    if (command == "merge") {
      usage = kMergeUsage;
      return Merge(args);
    }
    if (command == "export") {
      usage = kExportUsage;
      return Export(args);
    }
    if (command == "search") {
      usage = kSearchUsage;
      return Search(args);
    }
    if (command == "validate") {
      usage = kValidateUsage;
      return Validate(args);
    }
    throw UsageError("unknown command '" + command + "'");
  } catch (const HelpRequested&) {
    std::fputs(usage, stdout);
    return 0;
  } catch (const usvdmpc::InputError& e) {
    std::fprintf(stderr, "usvdmpc: error: %s\n", e.what());
    return kExitBadInput;
  } catch (const UsageError& e) {
    // Arguments are echoed in the message: cut, like InputError's.
    std::fprintf(stderr, "usvdmpc: %s\n%s", usvdmpc::ElideForMessage(e.what(), 600).c_str(),
                 usage);
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "usvdmpc: internal error: %s\n",
                 usvdmpc::ElideForMessage(e.what(), 1000).c_str());
    return kExitInternal;
  }
}
