// usvdmpc validate FILE.json: a scenario or a sweep, checked as a run or a
// sweep would check it, without running anything.
#include <cstdio>

#include "common.h"
#include "usvdmpc/scenario_io.h"
#include "usvdmpc/sweep.h"

namespace usvdmpc::cli {

const char* const kValidateUsage =
    "usage: usvdmpc validate FILE.json\n"
    "  Checks a scenario or a sweep file (every cell, every draw at its bounds) and\n"
    "  prints what it describes. Exit 0 when valid, 2 with the file, the JSON path and\n"
    "  the reason when not.\n";

int Validate(const std::vector<std::string>& args) {
  for (const std::string& a : args) {
    if (IsHelp(a)) throw HelpRequested();
  }
  if (args.size() != 1) throw UsageError("validate takes exactly one file");
  if (LooksLikeSweep(ReadJsonFile(args[0]))) {
    const SweepSpec spec = LoadSweep(args[0]);
    ValidateSweep(spec);
    size_t keys = 0;
    for (const SubGrid& g : spec.grids) keys += g.axes.size();
    std::printf("%s: valid sweep '%s' (%lld cells in %zu grid(s) x %d trials = %lld trials; "
                "%zu grid keys, %zu random keys)\n",
                args[0].c_str(), spec.name.c_str(), CellCount(spec), spec.grids.size(),
                spec.trials, TotalTrials(spec), keys, spec.random.size());
    return 0;
  }
  const Scenario s = LoadScenario(args[0]);
  for (const std::string& w : ScenarioWarnings(s)) {
    std::fprintf(stderr, "usvdmpc: warning: %s: %s\n", args[0].c_str(), w.c_str());
  }
  std::printf("%s: valid scenario '%s' (%d vessels, %d steps, %zu faults)\n", args[0].c_str(),
              s.name.c_str(), s.num_vessels(), s.steps, s.faults.size());
  return 0;
}

}  // namespace usvdmpc::cli
