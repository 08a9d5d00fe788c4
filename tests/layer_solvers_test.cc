// The Ceres layer solvers (issue 4 tuning): optimum against the independent
// dense reference solver on real recorded paper problems, the flattened
// lower-layer dynamics against the vessel model, and the benchmark instances.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "support/bench_instances.h"
#include "usvdmpc/layers/lower_layer.h"
#include "usvdmpc/layers/reference_solver.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"
#include "usvdmpc/layers/upper_layer.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {
namespace {

const RecordedProblems& PaperFaultProblems() {
  static const RecordedProblems recorded = RecordProblems(
      LoadScenario(std::string(USVDMPC_SOURCE_DIR) + "/experiments/paper_faults.json"), 5);
  return recorded;
}

// The same trial with the steady-state tau_eq (lower.input_reference): the
// rudder's tau_eq,r is ~10^2 outside |tau_r| <= 1 while the command turns,
// so most lower problems pin it at a bound.
const RecordedProblems& PaperFaultProblemsSteadyState() {
  static const RecordedProblems recorded = RecordProblems(
      LoadScenario(std::string(USVDMPC_SOURCE_DIR) + "/experiments/paper_faults.json",
                   {"lower.input_reference=steady_state"}),
      5);
  return recorded;
}

// Ceres stops on a relative cost change of 1e-8 per step (SPEC §7); the
// reference solver runs to a projected gradient of 1e-10. 1e-7 relative
// leaves a factor 10 over the measured largest gap (8.9e-9).
double CostTolerance(double cost) { return 1e-7 * (1.0 + cost); }

TEST(LayerSolversTest, UpperReachesTheReferenceOptimumOnPaperProblems) {
  const RecordedProblems& r = PaperFaultProblems();
  for (int neighbours : {0, 2, 3}) {
    const std::vector<UpperLayerProblem> instances = UpperBenchInstances(r, neighbours, 7);
    UpperLayerSolver ceres(r.upper_options);
    UpperReferenceSolver reference(r.upper_options);
    UpperLayerSolution a, b;
    for (size_t i = 0; i < instances.size(); ++i) {
      ceres.Solve(instances[i], &a);
      reference.Solve(instances[i], &b);
      ASSERT_EQ(a.status, SolveStatus::kConverged) << "instance " << i;
      EXPECT_NEAR(a.cost, b.cost, CostTolerance(b.cost))
          << "neighbours " << neighbours << ", instance " << i;
      EXPECT_NEAR(a.cost, UpperCost(r.upper_options, instances[i], a.inputs),
                  1e-12 * (1.0 + a.cost));
    }
  }
}

// On the paper's problems with either tau_eq reading; with the steady-state
// one the lower layer pins the rudder at its bound on most of them: the case
// the active set exists for.
TEST(LayerSolversTest, LowerReachesTheReferenceOptimumOnPaperProblems) {
  for (const RecordedProblems* r : {&PaperFaultProblems(), &PaperFaultProblemsSteadyState()}) {
    LowerLayerSolver ceres(r->model, r->lower_options);
    LowerReferenceSolver reference(r->model, r->lower_options);
    LowerLayerSolution a, b;
    int at_bound = 0;
    for (size_t i = 0; i < r->lower.size(); ++i) {
      ceres.Solve(r->lower[i], &a);
      reference.Solve(r->lower[i], &b);
      ASSERT_EQ(a.status, SolveStatus::kConverged) << "instance " << i;
      EXPECT_NEAR(a.cost, b.cost, CostTolerance(b.cost)) << "instance " << i;
      for (const Eigen::Vector2d& tau : a.inputs) {
        EXPECT_LE(tau.cwiseAbs().maxCoeff(), 1.0);
        at_bound += tau.cwiseAbs().maxCoeff() == 1.0 ? 1 : 0;
      }
    }
    if (r == &PaperFaultProblemsSteadyState()) {
      EXPECT_GT(at_bound, 100);
    }
  }
}

// The functor's flattened dynamics (monomials of nu, zero terms dropped)
// give the cost of the vessel model's own RK4 (LowerCost) up to rounding, on
// both presets, with and without prediction substeps. The second problem
// starts in a hard turn with sway and yaw rate of opposite signs and asks for
// the opposite turn, so the sway/yaw cross terms of the CyberShip II damping
// (|r| v, |v| r, |v| v and |r| r in both rows) are large and change sign.
TEST(LayerSolversTest, LowerCostMatchesTheVesselModel) {
  struct Case {
    Eigen::Vector3d nu0, nu_ref, tau_d;
    Eigen::Vector2d warm;
  };
  const Case cases[] = {
      {{0.4, 0.05, -0.03}, {0.6, 0.0, 0.02}, {0.05, -0.02, 0.01}, {0.1, -0.1}},
      {{0.5, -0.15, 0.4}, {0.3, 0.1, -0.3}, {-0.03, 0.04, -0.02}, {0.8, -1.0}},
  };
  for (const std::string preset : {"paper", "cybership2"}) {
    Scenario s;
    s.vessel = preset;
    const VesselModel model = MakeVesselModel(preset);
    LowerLayerOptions o = LowerOptionsFor(s, model);
    o.input_min = model.tau_min;
    o.input_max = model.tau_max;
    LowerLayerSolver solver(model, o);
    for (const Case& c : cases) {
      LowerLayerProblem p;
      p.nu0 = c.nu0;
      p.nu_ref.assign(o.np + 1, c.nu_ref);
      p.tau_eq = EquilibriumInput(model, p.nu_ref[1]);
      p.tau_d = c.tau_d;
      p.warm_start.assign(o.nc, c.warm);
      LowerLayerSolution sol;
      solver.Solve(p, &sol);
      SCOPED_TRACE(testing::Message() << preset << ", nu0 = " << c.nu0.transpose());
      ASSERT_NE(sol.status, SolveStatus::kFailure);
      EXPECT_NEAR(sol.cost, LowerCost(model, o, p, sol.inputs), 1e-12 * (1.0 + sol.cost));
    }
  }
}

TEST(LayerSolversTest, BenchInstancesHaveTheRequestedNeighboursAndAreReproducible) {
  const RecordedProblems& r = PaperFaultProblems();
  EXPECT_EQ(r.steps, 50);
  EXPECT_EQ(r.upper_options.np, 5);
  EXPECT_EQ(r.upper_options.nc, BenchControlHorizon(5));
  EXPECT_EQ(r.lower.size(), 300u);
  for (int neighbours = 0; neighbours <= 3; ++neighbours) {
    const std::vector<UpperLayerProblem> a = UpperBenchInstances(r, neighbours, 11);
    const std::vector<UpperLayerProblem> b = UpperBenchInstances(r, neighbours, 11);
    ASSERT_EQ(a.size(), 250u);  // 5 followers x 50 steps
    for (size_t i = 0; i < a.size(); ++i) {
      ASSERT_EQ(a[i].neighbours.size(), static_cast<size_t>(neighbours));
      for (size_t j = 0; j < a[i].neighbours.size(); ++j) {
        EXPECT_EQ(a[i].neighbours[j].trajectory.size(), 6u);
        EXPECT_EQ(a[i].neighbours[j].trajectory, b[i].neighbours[j].trajectory);
        EXPECT_EQ(a[i].neighbours[j].offset_difference, b[i].neighbours[j].offset_difference);
      }
    }
  }
  EXPECT_EQ(BenchControlHorizon(3), 2);
  EXPECT_EQ(BenchControlHorizon(20), 19);
  EXPECT_EQ(BenchControlHorizon(1), 1);
}

}  // namespace
}  // namespace usvdmpc
