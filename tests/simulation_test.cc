// Solver failures inside a trial, injected through TrialOptions::hooks:
// the controller falls back on its warm start, the failure is counted and
// logged as a solver_failure event, the trial carries on, and a trial whose
// vessels ran on the fallback alone is not a success.
#include "usvdmpc/sim/simulation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <vector>

#include "usvdmpc/io/scenario_io.h"
#include "support/function_hooks.h"

namespace usvdmpc {
namespace {

using nlohmann::json;

std::vector<Event> SolverFailures(const TrialResult& r) {
  std::vector<Event> out;
  std::copy_if(r.events.begin(), r.events.end(), std::back_inserter(out),
               [](const Event& e) { return e.type == EventType::kSolverFailure; });
  return out;
}

TEST(SolverFailureTest, AChosenSolveFailsAndTheControllerAppliesItsWarmStart) {
  const Scenario s = LoadScenario(USVDMPC_SOURCE_DIR "/experiments/paper_faults.json");
  TrialWorkspace workspace;
  TrialOptions plain;
  const TrialResult baseline = RunTrial(s, plain, &workspace);
  ASSERT_EQ(baseline.upper.failures + baseline.lower.failures, 0);

  // Vessel 2's upper solve of step 10 fails; vessel 3's lower solve of step
  // 12 returns NaN, which the solver's finiteness check must catch.
  Eigen::Vector3d upper_warm = Eigen::Vector3d::Constant(99);
  Eigen::Vector2d lower_warm = Eigen::Vector2d::Constant(99);
  FunctionHooks hooks;
  hooks.upper = [&](int i, int t, const UpperLayerProblem& p) {
    if (i == 1 && t == 10) upper_warm = p.warm_start[0];
  };
  hooks.lower = [&](int i, int t, const LowerLayerProblem& p) {
    if (i == 2 && t == 12) lower_warm = p.warm_start[0];
  };
  hooks.fault = [](Layer layer, int i, int t) {
    if (layer == Layer::kUpper && i == 1 && t == 10) return SolveFault::kFailure;
    if (layer == Layer::kLower && i == 2 && t == 12) return SolveFault::kNonFinite;
    return SolveFault::kNone;
  };
  TrialOptions options;
  options.hooks = &hooks;
  const TrialResult r = RunTrial(s, options, &workspace);

  EXPECT_EQ(r.steps_run, s.steps);  // the trial carried on
  EXPECT_EQ(r.upper.failures, 1);
  EXPECT_EQ(r.lower.failures, 1);
  EXPECT_EQ(r.upper.solve_us.size(), baseline.upper.solve_us.size());
  const std::vector<Event> failures = SolverFailures(r);
  ASSERT_EQ(failures.size(), 2u);
  EXPECT_EQ(failures[0].step, 10);
  EXPECT_EQ(failures[0].vessel, 1);  // 0-based, as the hook's vessel
  EXPECT_EQ(failures[0].layer, Layer::kUpper);
  EXPECT_EQ(failures[1].step, 12);
  EXPECT_EQ(failures[1].vessel, 2);
  EXPECT_EQ(failures[1].layer, Layer::kLower);

  // The fallback: the warm start (the previous plan shifted), kept in bounds;
  // the solutions around it are the solver's own.
  const Eigen::Vector3d upper_fallback =
      upper_warm.cwiseMax(Eigen::Vector3d::Constant(-2)).cwiseMin(Eigen::Vector3d::Constant(2));
  EXPECT_EQ(r.vessels[1].upper_input[10], upper_fallback);
  EXPECT_NE(baseline.vessels[1].upper_input[10], upper_fallback);
  const Eigen::Vector2d lower_fallback =
      lower_warm.cwiseMax(Eigen::Vector2d::Constant(-1)).cwiseMin(Eigen::Vector2d::Constant(1));
  EXPECT_EQ(r.vessels[2].lower_input[12], lower_fallback);
  EXPECT_TRUE(r.vessels[2].lower_input[13].allFinite());
  for (int t = 0; t < 10; ++t) {
    EXPECT_EQ(r.vessels[1].upper_input[t], baseline.vessels[1].upper_input[t]) << t;
  }
  // One fallback step does not spoil the paper scenario.
  EXPECT_EQ(r.metrics.success, baseline.metrics.success);
}

// The paper fleet placed exactly on its slots, heading along the path at the
// reference speed: the warm start alone (the initial velocity) holds the
// formation, so only the rule on failed solves can tell.
Scenario OnTheSlots() {
  return ScenarioFromJson(
      json{{"steps", 20},
           {"initial",
            {{"poses", {{2, 8, 0}, {1, 9, 0}, {1, 7, 0}, {0, 10, 0}, {0, 8, 0}, {0, 6, 0}}}}}},
      "on_the_slots");
}

TEST(SolverFailureTest, ATrialWhoseSolvesAllFailIsNotASuccess) {
  const Scenario s = OnTheSlots();
  TrialWorkspace workspace;
  const TrialResult healthy = RunTrial(s, TrialOptions{}, &workspace);
  ASSERT_TRUE(healthy.metrics.success);

  for (const Layer failing : {Layer::kUpper, Layer::kLower}) {
    for (const SolveFault fault : {SolveFault::kFailure, SolveFault::kNonFinite}) {
      FunctionHooks inject;
      inject.fault = [&](Layer layer, int, int) {
        return layer == failing ? fault : SolveFault::kNone;
      };
      TrialOptions options;
      options.hooks = &inject;
      const TrialResult r = RunTrial(s, options, &workspace);
      const LayerSolveRecord& record = failing == Layer::kUpper ? r.upper : r.lower;
      const int solves = static_cast<int>(record.solve_us.size());
      EXPECT_EQ(r.steps_run, s.steps);
      EXPECT_EQ(solves, s.steps * s.num_vessels());
      EXPECT_EQ(record.failures, solves);
      EXPECT_EQ(static_cast<int>(SolverFailures(r).size()), solves);
      // The formation held on the fallback alone...
      EXPECT_LT(r.metrics.final_formation_error, s.success.tolerance);
      EXPECT_FALSE(r.metrics.diverged);
      // ...but nothing was solved: not a success.
      EXPECT_FALSE(r.metrics.success) << ToString(failing);
    }
  }

  // One vessel whose every upper solve fails is enough.
  FunctionHooks vessel_4;
  vessel_4.fault = [](Layer layer, int i, int) {
    return i == 3 && layer == Layer::kUpper ? SolveFault::kFailure : SolveFault::kNone;
  };
  TrialOptions options;
  options.hooks = &vessel_4;
  const TrialResult r = RunTrial(s, options, &workspace);
  EXPECT_EQ(r.upper.failures, s.steps);
  EXPECT_FALSE(r.metrics.success);
  // All but one of its solves failing leaves the success rule to E.
  FunctionHooks all_but_one;
  all_but_one.fault = [](Layer layer, int i, int t) {
    return i == 3 && layer == Layer::kUpper && t != 0 ? SolveFault::kFailure : SolveFault::kNone;
  };
  options.hooks = &all_but_one;
  EXPECT_TRUE(RunTrial(s, options, &workspace).metrics.success);
}

}  // namespace
}  // namespace usvdmpc
