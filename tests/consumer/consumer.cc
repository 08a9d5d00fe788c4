// A user's program: loads a scenario, overrides it, runs one trial and
// prints its metrics, runs a small sweep over it and writes its summary,
// through the installed headers and the core library only (no NLopt, no
// MPI: tests/consumer_test.sh builds it with both hidden); and
// builds upper-layer solvers from options the library must refuse (a
// control horizon out of range, longer than the prediction, or no
// prediction at all), each with std::invalid_argument and not a crash.
#include <cstdio>
#include <stdexcept>
#include <string>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/layers/upper_layer.h"
#include "usvdmpc/mc/summary.h"
#include "usvdmpc/mc/sweep.h"
#include "usvdmpc/mc/sweep_runner.h"
#include "usvdmpc/sim/simulation.h"

namespace {

// Prints one line per case: "consumer: rejected np=.. nc=..: <message>", or
// "consumer: ACCEPTED ..." when the constructor did not throw. Returns the
// number of cases that were not refused.
int RefuseBadHorizons() {
  struct Case {
    int np, nc;
  };
  const Case cases[] = {{30, 0}, {30, 21}, {30, 25}, {30, -1}, {5, 8}, {0, 4}};
  int accepted = 0;
  for (const Case& c : cases) {
    usvdmpc::UpperLayerOptions options;
    options.np = c.np;
    options.nc = c.nc;
    try {
      usvdmpc::UpperLayerSolver solver(options);
      std::printf("consumer: ACCEPTED np=%d nc=%d\n", c.np, c.nc);
      ++accepted;
    } catch (const std::invalid_argument& e) {
      std::printf("consumer: rejected np=%d nc=%d: %s\n", c.np, c.nc, e.what());
    }
  }
  return accepted;
}

// A sweep of 2 cells x 3 trials over the scenario file, 10 steps a trial;
// true when every trial completed and the summary has both cells.
bool SmallSweep(const std::string& scenario_file) {
  const nlohmann::ordered_json doc = {
      {"name", "consumer_sweep"},
      {"scenario", scenario_file},
      {"seed", 7},
      {"trials", 3},
      {"grid", {{"steps", {10}}, {"pv.sigma", {0.3, 0.5}}}},
  };
  const usvdmpc::SweepSpec spec = usvdmpc::SweepFromJson(doc, "consumer_sweep", ".");
  usvdmpc::SweepRunOptions options;
  options.threads = 2;
  const usvdmpc::SweepResult result = usvdmpc::RunSweep(spec, options);
  usvdmpc::SweepRunInfo info;
  info.threads = result.threads;
  info.trials_run = usvdmpc::TotalTrials(spec);
  const nlohmann::json summary =
      usvdmpc::SweepSummaryJson(spec, result.accumulators, result.stopped_by_rule, info);
  long long completed = 0;
  for (const auto& cell : result.accumulators) completed += cell.trials();
  std::printf("consumer: sweep of %zu cells, %lld of %lld trials completed, schema %s\n",
              summary.at("cells").size(), completed, usvdmpc::TotalTrials(spec),
              summary.at("schema").get<std::string>().c_str());
  return summary.at("cells").size() == 2 && completed == 6;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: consumer SCENARIO.json\n");
    return 2;
  }
  if (RefuseBadHorizons() != 0) return 1;
  try {
    const usvdmpc::Scenario scenario = usvdmpc::LoadScenario(argv[1], {"steps=10"});
    usvdmpc::TrialWorkspace workspace;
    const usvdmpc::TrialResult result =
        usvdmpc::RunTrial(scenario, usvdmpc::TrialOptions{}, &workspace);
    std::printf("consumer: %d vessels, %d steps, final formation error %.3g, success %s\n",
                scenario.num_vessels(), result.steps_run, result.metrics.final_formation_error,
                result.metrics.success ? "true" : "false");
    if (result.steps_run != scenario.steps) return 1;
    return SmallSweep(argv[1]) ? 0 : 1;
  } catch (const usvdmpc::InputError& e) {
    std::fprintf(stderr, "consumer: %s\n", e.what());
    return 2;
  }
}
