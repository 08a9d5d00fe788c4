// The solver backend of each layer (`upper.solver`, `lower.solver`): the
// `reference` backend returns the reference solver's optimum, a reference
// solve that does not converge is solved again by Ceres from the same warm
// start (ending exactly where the Ceres backend ends) and counted, and the
// scenario reader accepts the keys and refuses what the reference solver
// cannot predict.
#include <gtest/gtest.h>

#include <functional>
#include <utility>
#include <string>
#include <vector>

#include "layers/solve_injection.h"
#include "support/bench_instances.h"
#include "support/function_hooks.h"
#include "usvdmpc/layers/lower_layer.h"
#include "usvdmpc/layers/reference_solver.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"
#include "usvdmpc/layers/upper_layer.h"

namespace usvdmpc {
namespace {

using internal::SolveInjection;

std::string Experiment(const std::string& name) {
  return std::string(USVDMPC_SOURCE_DIR) + "/experiments/" + name;
}

Scenario PaperFaults(const std::vector<std::string>& sets = {}) {
  return LoadScenario(Experiment("paper_faults.json"), sets);
}

// The problems of a trial closed by the reference backend in both layers,
// at N_p = np and N_c = nc (both layers).
const RecordedProblems& ReferenceLoopProblems(int np, int nc) {
  static std::vector<std::pair<std::pair<int, int>, RecordedProblems>> cache;
  for (const auto& [key, r] : cache) {
    if (key == std::pair{np, nc}) return r;
  }
  cache.emplace_back(std::pair{np, nc},
                     RecordProblems(PaperFaults({"upper.solver=\"reference\"",
                                                 "lower.solver=\"reference\"",
                                                 "horizon.np=" + std::to_string(np),
                                                 "horizon.nc=" + std::to_string(nc)}),
                                    0));
  return cache.back().second;
}

const RecordedProblems& ReferenceLoopProblems() { return ReferenceLoopProblems(5, 4); }

TEST(SolverBackendTest, ReferenceBackendReturnsTheReferenceSolversOptimum) {
  const RecordedProblems& r = ReferenceLoopProblems();
  ASSERT_EQ(r.upper_options.solver, SolverBackend::kReference);
  ASSERT_EQ(r.lower_options.solver, SolverBackend::kReference);
  UpperLayerSolver backend(r.upper_options);
  UpperReferenceSolver reference(r.upper_options);
  UpperLayerSolution a, b;
  for (size_t i = 0; i < r.upper.size(); ++i) {
    backend.Solve(r.upper[i], &a);
    reference.Solve(r.upper[i], &b);
    ASSERT_EQ(a.status, SolveStatus::kConverged) << "upper instance " << i;
    EXPECT_FALSE(a.fallback);
    EXPECT_EQ(a.inputs, b.inputs) << "upper instance " << i;
    EXPECT_EQ(a.cost, b.cost);
    EXPECT_EQ(a.iterations, b.iterations);
  }
  LowerLayerSolver lower_backend(r.model, r.lower_options);
  LowerReferenceSolver lower_reference(r.model, r.lower_options);
  LowerLayerSolution c, d;
  for (size_t i = 0; i < r.lower.size(); ++i) {
    lower_backend.Solve(r.lower[i], &c);
    lower_reference.Solve(r.lower[i], &d);
    ASSERT_EQ(c.status, SolveStatus::kConverged) << "lower instance " << i;
    EXPECT_FALSE(c.fallback);
    EXPECT_EQ(c.inputs, d.inputs) << "lower instance " << i;
    EXPECT_EQ(c.cost, d.cost);
  }
}

// Every problem of the reference backend's own closed loop converges without
// the fallback at the horizons benchmarked, with N_c = N_p - 1 and N_c = 4.
// Near the optimum of a problem whose cost is at rounding level (a leader on
// its path, ~1e-9 at N_p 5, ~1e-20 at N_p 20) the solver used to repeat
// steps of 1e-18 until the 200-iteration cap.
TEST(SolverBackendTest, ReferenceConvergesOnItsOwnClosedLoopAtEveryHorizon) {
  for (auto [np, nc] : {std::pair{3, 2}, std::pair{5, 4}, std::pair{10, 9}, std::pair{10, 4},
                        std::pair{20, 19}, std::pair{20, 4}}) {
    const RecordedProblems& r = ReferenceLoopProblems(np, nc);
    UpperReferenceSolver upper(r.upper_options);
    UpperLayerSolution a;
    for (size_t i = 0; i < r.upper.size(); ++i) {
      upper.Solve(r.upper[i], &a);
      ASSERT_EQ(a.status, SolveStatus::kConverged) << "N_p " << np << ", N_c " << nc << ", upper instance " << i;
      EXPECT_LT(a.iterations, 50) << "N_p " << np << ", N_c " << nc << ", upper instance " << i;
    }
    LowerReferenceSolver lower(r.model, r.lower_options);
    LowerLayerSolution b;
    for (size_t i = 0; i < r.lower.size(); ++i) {
      lower.Solve(r.lower[i], &b);
      ASSERT_EQ(b.status, SolveStatus::kConverged) << "N_p " << np << ", N_c " << nc << ", lower instance " << i;
      EXPECT_LT(b.iterations, 50) << "N_p " << np << ", N_c " << nc << ", lower instance " << i;
    }
  }
}

TEST(SolverBackendTest, AFallbackEndsExactlyWhereTheCeresBackendEnds) {
  const RecordedProblems& r = ReferenceLoopProblems();
  UpperLayerOptions ceres_options = r.upper_options;
  ceres_options.solver = SolverBackend::kCeres;
  UpperLayerSolver backend(r.upper_options), ceres(ceres_options);
  UpperReferenceSolver reference(r.upper_options);
  UpperLayerSolution a, b, c;
  for (size_t i = 0; i < r.upper.size(); i += 7) {
    SolveInjection::Solve(&backend, r.upper[i], &a, SolveFault::kReferenceNoConvergence);
    // No effect on the Ceres backend:
    SolveInjection::Solve(&ceres, r.upper[i], &b, SolveFault::kReferenceNoConvergence);
    reference.Solve(r.upper[i], &c);
    EXPECT_TRUE(a.fallback);
    EXPECT_FALSE(b.fallback);
    EXPECT_EQ(a.status, b.status);
    EXPECT_EQ(a.inputs, b.inputs) << "upper instance " << i;
    EXPECT_EQ(a.trajectory, b.trajectory);
    EXPECT_EQ(a.cost, b.cost);
    EXPECT_EQ(a.iterations, b.iterations + c.iterations);  // both solves counted
  }
  LowerLayerOptions lower_ceres_options = r.lower_options;
  lower_ceres_options.solver = SolverBackend::kCeres;
  LowerLayerSolver lower_backend(r.model, r.lower_options);
  LowerLayerSolver lower_ceres(r.model, lower_ceres_options);
  LowerLayerSolution d, e;
  for (size_t i = 0; i < r.lower.size(); i += 7) {
    SolveInjection::Solve(&lower_backend, r.lower[i], &d,
                          SolveFault::kReferenceNoConvergence);
    lower_ceres.Solve(r.lower[i], &e);
    EXPECT_TRUE(d.fallback);
    EXPECT_EQ(d.inputs, e.inputs) << "lower instance " << i;
    EXPECT_EQ(d.cost, e.cost);
  }
}

// A failure injected into a reference-backend solve falls back on the warm
// start exactly as the Ceres backend does.
TEST(SolverBackendTest, AFailureFallsBackOnTheWarmStartWithEitherBackend) {
  const RecordedProblems& r = ReferenceLoopProblems();
  UpperLayerOptions ceres_options = r.upper_options;
  ceres_options.solver = SolverBackend::kCeres;
  UpperLayerSolver backend(r.upper_options), ceres(ceres_options);
  for (SolveFault fault : {SolveFault::kFailure, SolveFault::kNonFinite}) {
    UpperLayerSolution a, b;
    SolveInjection::Solve(&backend, r.upper[40], &a, fault);
    SolveInjection::Solve(&ceres, r.upper[40], &b, fault);
    EXPECT_EQ(a.status, SolveStatus::kFailure);
    EXPECT_EQ(a.inputs, b.inputs);
    EXPECT_EQ(a.trajectory, b.trajectory);
    EXPECT_EQ(a.cost, b.cost);
  }
}

TEST(SolverBackendTest, TrialCountsReferenceSolvesAndFallbacks) {
  const Scenario s = PaperFaults({"upper.solver=\"reference\"", "lower.solver=\"reference\""});
  TrialWorkspace workspace;
  // Vessel 3's upper solves at steps 10..14 and vessel 1's lower solves at
  // steps 20..22 are handed to Ceres.
  FunctionHooks inject;
  inject.fault = [](Layer layer, int i, int t) {
    const bool upper = layer == Layer::kUpper && i == 2 && t >= 10 && t < 15;
    const bool lower = layer == Layer::kLower && i == 0 && t >= 20 && t < 23;
    return upper || lower ? SolveFault::kReferenceNoConvergence : SolveFault::kNone;
  };
  TrialOptions options;
  options.hooks = &inject;
  const TrialResult r = RunTrial(s, options, &workspace);
  const int solves = s.steps * s.num_vessels();
  EXPECT_EQ(r.upper.reference_solves, solves);
  EXPECT_EQ(r.lower.reference_solves, solves * s.lower.substeps);
  EXPECT_EQ(r.upper.fallbacks, 5);
  EXPECT_EQ(r.lower.fallbacks, 3);
  EXPECT_EQ(r.upper.failures + r.lower.failures, 0);

  // The Ceres backend runs no reference solve.
  const TrialResult c = RunTrial(PaperFaults(), TrialOptions(), &workspace);
  EXPECT_EQ(c.upper.reference_solves, 0);
  EXPECT_EQ(c.upper.fallbacks, 0);
  EXPECT_EQ(c.lower.reference_solves, 0);
}

// Closed loop: both backends reach the same events on the paper's fault
// scenario; E differs only by the solvers' stopping rules (Ceres stops on a
// relative cost change of 1e-8, the reference solver at a KKT point).
TEST(SolverBackendTest, BothBackendsGiveTheSameEventsOnThePaperFaults) {
  TrialWorkspace workspace;
  const TrialResult c = RunTrial(PaperFaults(), TrialOptions(), &workspace);
  const TrialResult r = RunTrial(
      PaperFaults({"upper.solver=\"reference\"", "lower.solver=\"reference\""}), TrialOptions(),
      &workspace);
  ASSERT_EQ(c.events.size(), r.events.size());
  for (size_t k = 0; k < c.events.size(); ++k) {
    EXPECT_EQ(c.events[k].type, r.events[k].type);
    EXPECT_EQ(c.events[k].step, r.events[k].step);
    EXPECT_EQ(c.events[k].sender, r.events[k].sender);
    EXPECT_EQ(c.events[k].receiver, r.events[k].receiver);
  }
  ASSERT_EQ(c.formation_error.size(), r.formation_error.size());
  for (size_t t = 0; t < c.formation_error.size(); ++t) {
    EXPECT_NEAR(c.formation_error[t], r.formation_error[t], 1e-3) << "step " << t;
  }
  EXPECT_EQ(c.metrics.success, r.metrics.success);
}

TEST(SolverBackendTest, ScenarioKeysAreReadAndCheckedByPath) {
  EXPECT_EQ(PaperFaults().upper.solver, SolverBackend::kCeres);
  EXPECT_EQ(PaperFaults().lower.solver, SolverBackend::kCeres);
  const Scenario s = PaperFaults({"upper.solver=\"reference\"", "lower.solver=\"ceres\""});
  EXPECT_EQ(s.upper.solver, SolverBackend::kReference);
  EXPECT_EQ(s.lower.solver, SolverBackend::kCeres);
  std::string why;
  EXPECT_TRUE(IsValidScenarioPath("upper.solver", &why)) << why;
  EXPECT_TRUE(IsValidScenarioPath("lower.solver", &why)) << why;
  for (const std::string& set : {std::string("upper.solver=\"fast\""),
                                 std::string("lower.solver=1")}) {
    try {
      PaperFaults({set});
      ADD_FAILURE() << set << " was accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.json_path(), set.substr(0, 12)) << e.what();
    }
  }
}

// CyberShip II predicts with RK4 steps of at most 0.25 s: the reference
// solver (one RK4 step per lower period) fits its ready scenario (dt 1 s, 5
// lower substeps) but not a 1 s lower period.
TEST(SolverBackendTest, ReferenceLowerSolverIsRefusedWhereItCannotPredict) {
  EXPECT_NO_THROW(LoadScenario(Experiment("cybership2.json"), {"lower.solver=\"reference\""}));
  try {
    LoadScenario(Experiment("cybership2.json"),
                 {"lower.solver=\"reference\"", "lower.substeps=1"});
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.json_path(), "lower.solver");
    EXPECT_NE(std::string(e.what()).find("lower.substeps >= 4"), std::string::npos) << e.what();
  }
  // The controller's vessel decides (here a paper-model plant, CyberShip II
  // controller).
  try {
    LoadScenario(Experiment("paper.json"),
                 {"lower.solver=\"reference\"", "controller.vessel=\"cybership2\""});
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.json_path(), "lower.solver") << e.what();
  }
}

}  // namespace
}  // namespace usvdmpc
