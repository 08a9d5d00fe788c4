// usvdmpc validate FILE.json: a scenario, a sweep or a search, checked as a
// run, a sweep or a search would check it, without running anything.
#include <cstdio>

#include "common.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/search/search.h"
#include "usvdmpc/mc/sweep.h"

namespace usvdmpc::cli {

const char* const kValidateUsage =
    "usage: usvdmpc validate FILE.json\n"
    "  Checks a scenario, a sweep (every cell, every draw at its bounds) or a search\n"
    "  file (every box key at its bounds and choices) and prints what it describes.\n"
    "  Exit 0 when valid, 2 with the file, the JSON path and the reason when not.\n";

int Validate(const std::vector<std::string>& args) {
  for (const std::string& a : args) {
    if (IsHelp(a)) throw HelpRequested();
  }
  if (args.size() != 1) throw UsageError("validate takes exactly one file");
  const nlohmann::json doc = ReadJsonFile(args[0]);
  // A search also has `scenario` and `seed`: it is told apart first.
  if (LooksLikeSearch(doc)) {
    const SearchSpec spec = LoadSearch(args[0]);
    ValidateSearch(spec);
    size_t choices = 0, integers = 0;
    for (const DrawSpec& d : spec.box) {
      choices += d.kind == DrawKind::kChoice || d.kind == DrawKind::kEdges;
      integers += d.kind == DrawKind::kUniformInt;
    }
    std::printf("%s: valid search '%s' (%zu box keys: %zu continuous, %zu integer, %zu choice "
                "in %lld combinations; %s %s; %lld trials per method = %lld points x %d "
                "replications)\n",
                args[0].c_str(), spec.name.c_str(), spec.box.size(),
                spec.box.size() - choices - integers, integers, choices, spec.arms(),
                ToString(spec.objective.sense), ToString(spec.objective.score), spec.budget,
                spec.points(), spec.replications);
    return 0;
  }
  if (LooksLikeSweep(doc)) {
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
