// A user's program: loads a scenario, overrides it, runs one trial and
// prints its metrics, through the installed headers and library only; and
// builds upper-layer solvers from options the library must refuse (a
// control horizon out of range, longer than the prediction, or no
// prediction at all), each with std::invalid_argument and not a crash.
#include <cstdio>
#include <stdexcept>
#include <string>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/layers/upper_layer.h"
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
    return result.steps_run == scenario.steps ? 0 : 1;
  } catch (const usvdmpc::InputError& e) {
    std::fprintf(stderr, "consumer: %s\n", e.what());
    return 2;
  }
}
