// upper.starts: extra starts of the upper layer's solve (issue 12, local
// minima at long horizons; bench/README.md "Multi-start on the upper
// layer"). At N_p 10 the first step's problems of the paper fault scenario
// have optima below the one the warm start (the initial velocity) leads to;
// the extra starts find one, never keep a worse one, draw the same starts
// for the same problem, and the default (0) leaves the solve and a trial as
// they were.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "support/bench_instances.h"
#include "usvdmpc/scenario_io.h"
#include "usvdmpc/simulation.h"
#include "usvdmpc/upper_layer.h"

namespace usvdmpc {
namespace {

Scenario PaperFaults(const std::vector<std::string>& sets = {}) {
  return LoadScenario(std::string(USVDMPC_SOURCE_DIR) + "/experiments/paper_faults.json", sets);
}

// The first step's upper problems (every vessel) at N_p 10, N_c 9.
std::vector<UpperLayerProblem> FirstStepProblems(UpperLayerOptions* options) {
  static const RecordedProblems r =
      RecordProblems(PaperFaults({"horizon.np=10", "horizon.nc=9"}), 0);
  *options = r.upper_options;
  return {r.upper.begin(), r.upper.begin() + r.num_vessels};
}

TEST(UpperStartsTest, ExtraStartsFindALowerCostWhereTheWarmStartIsStuck) {
  for (SolverBackend backend : {SolverBackend::kCeres, SolverBackend::kReference}) {
    UpperLayerOptions options;
    const std::vector<UpperLayerProblem> problems = FirstStepProblems(&options);
    options.solver = backend;
    UpperLayerSolver warm(options);
    options.starts = 16;
    UpperLayerSolver multi(options);
    int improved = 0;
    for (size_t i = 0; i < problems.size(); ++i) {
      UpperLayerSolution a, b;
      warm.Solve(problems[i], &a);
      multi.Solve(problems[i], &b);
      const double ca = UpperCost(options, problems[i], a.inputs);
      const double cb = UpperCost(options, problems[i], b.inputs);
      EXPECT_LE(cb, ca) << "vessel " << i << ": a worse optimum kept";
      if (cb < ca - 1e-6 * (1.0 + ca)) ++improved;
      EXPECT_GT(b.iterations, a.iterations);
      // The same problem draws the same starts: the same answer again.
      UpperLayerSolution c;
      multi.Solve(problems[i], &c);
      EXPECT_EQ(c.inputs, b.inputs);
    }
    EXPECT_GE(improved, 1) << "backend " << ToString(backend);
  }
}

TEST(UpperStartsTest, DefaultIsZeroAndChangesNothing) {
  EXPECT_EQ(UpperLayerOptions().starts, 0);
  const Scenario plain = PaperFaults({"horizon.np=10", "horizon.nc=9"});
  EXPECT_EQ(plain.upper.starts, 0);
  const Scenario zero = PaperFaults({"horizon.np=10", "horizon.nc=9", "upper.starts=0"});
  TrialOptions options;
  options.record_trace = false;
  TrialWorkspace w1, w2;
  const TrialResult a = RunTrial(plain, options, &w1);
  const TrialResult b = RunTrial(zero, options, &w2);
  EXPECT_EQ(a.formation_error, b.formation_error);
  EXPECT_EQ(ScenarioToJson(plain)["upper"]["starts"], 0);
}

// A sweep's workspace keeps its solvers across cells whose options match:
// upper.starts must be one of the options compared, or a cell with starts
// would run on the previous cell's solver without them.
TEST(UpperStartsTest, AWorkspaceReusedAcrossCellsHonoursStarts) {
  const Scenario plain = PaperFaults({"horizon.np=10", "horizon.nc=9", "steps=3"});
  const Scenario multi = PaperFaults({"horizon.np=10", "horizon.nc=9", "steps=3",
                                      "upper.starts=2"});
  TrialOptions options;
  options.record_trace = false;
  TrialWorkspace reused, fresh;
  RunTrial(plain, options, &reused);
  const TrialResult a = RunTrial(multi, options, &reused);
  const TrialResult b = RunTrial(multi, options, &fresh);
  EXPECT_EQ(a.formation_error, b.formation_error);
  EXPECT_EQ(a.upper.iterations, b.upper.iterations);
  TrialWorkspace other;
  const TrialResult c = RunTrial(plain, options, &other);
  EXPECT_GT(a.upper.iterations, c.upper.iterations);
}

TEST(UpperStartsTest, ReaderChecksTheRange) {
  EXPECT_EQ(PaperFaults({"upper.starts=3"}).upper.starts, 3);
  EXPECT_EQ(ScenarioToJson(PaperFaults({"upper.starts=3"}))["upper"]["starts"], 3);
  for (const char* bad : {"upper.starts=-1", "upper.starts=1.5", "upper.starts=33",
                          "upper.starts=\"two\""}) {
    try {
      PaperFaults({bad});
      ADD_FAILURE() << bad << " accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.json_path(), "upper.starts") << bad;
    }
  }
}

}  // namespace
}  // namespace usvdmpc
