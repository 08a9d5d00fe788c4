// A user's program: loads a scenario, overrides it, runs one trial and
// prints its metrics, through the installed headers and library only.
#include <cstdio>
#include <string>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: consumer SCENARIO.json\n");
    return 2;
  }
  try {
    const usvdmpc::Scenario scenario = usvdmpc::LoadScenario(argv[1], {"steps=10"});
    usvdmpc::TrialWorkspace workspace;
    const usvdmpc::TrialResult result =
        usvdmpc::RunTrial(scenario, usvdmpc::TrialOptions{}, &workspace);
    std::printf("consumer: %d vessels, %d steps, final formation error %.3g, success %s\n",
                scenario.num_vessels(), result.steps_run, result.metrics.final_formation_error,
                result.metrics.success ? "true" : "false");
    return result.steps_run == scenario.steps ? 0 : 1;
  } catch (const usvdmpc::InputError& e) {
    std::fprintf(stderr, "consumer: %s\n", e.what());
    return 2;
  }
}
