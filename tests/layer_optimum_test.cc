// Each layer's Ceres optimum against the independent dense reference solve of
// the same cost (include/usvdmpc/reference_solver.h) on random instances.
#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "usvdmpc/layers/reference_solver.h"
#include "usvdmpc/layers/upper_layer.h"
#include "usvdmpc/layers/lower_layer.h"

namespace usvdmpc {
namespace {

// A realistic instance of problem F_i: a vessel near its slot on a straight
// path, neighbours' plans near theirs, random heading errors.
UpperLayerProblem RandomUpperProblem(const UpperLayerOptions& o, int neighbours, std::mt19937* g) {
  std::uniform_real_distribution<double> off(-1.5, 1.5), ang(-1.2, 1.2), small(-0.3, 0.3);
  UpperLayerProblem p;
  p.z0 = Eigen::Vector3d(off(*g), 8.0 + off(*g), ang(*g));
  p.v_des = Eigen::Vector3d(1.0, 0.0, 0.0);
  p.d_hat = Eigen::Vector2d(small(*g), small(*g)) * 0.3;
  p.u_prev = Eigen::Vector3d(0.8 + small(*g), small(*g), small(*g));
  const Eigen::Vector2d start(off(*g), 8.0 + off(*g));
  for (int k = 0; k <= o.np; ++k) {
    p.z_des.emplace_back(start.x() + o.dt_s * k, start.y(), 0.0);
  }
  p.use_assumed = neighbours % 2 == 0;
  for (int k = 0; k <= o.np; ++k) {
    p.z_assumed.emplace_back(p.z0.x() + 1.8 * k + small(*g), p.z0.y() + small(*g), small(*g));
  }
  for (int j = 0; j < neighbours; ++j) {
    UpperNeighbour nb;
    nb.offset_difference = Eigen::Vector2d(off(*g), off(*g));
    for (int k = 0; k <= o.np; ++k) {
      nb.trajectory.emplace_back(p.z_des[k].x() - nb.offset_difference.x() + small(*g),
                                 p.z_des[k].y() - nb.offset_difference.y() + small(*g),
                                 small(*g));
    }
    p.neighbours.push_back(nb);
  }
  for (int k = 0; k < o.nc; ++k) p.warm_start.emplace_back(1.0, 0.0, 0.0);
  return p;
}

bool WithinBounds(const std::vector<Eigen::Vector3d>& u, const UpperLayerOptions& o) {
  return std::all_of(u.begin(), u.end(), [&](const Eigen::Vector3d& x) {
    return (x.array() >= o.input_min.array() - 1e-12).all() &&
           (x.array() <= o.input_max.array() + 1e-12).all();
  });
}

class UpperOptimum : public ::testing::TestWithParam<int> {};

TEST_P(UpperOptimum, CeresReachesTheReferenceOptimum) {
  std::mt19937 g(1234 + GetParam());
  UpperLayerOptions o;
  // Odd seeds get tight bounds, so that some inputs end on a bound; seeds 2
  // and 3 the rate term (upper.rate) and a sway held at zero (a zero-width
  // bound), as CyberShip II has them.
  if (GetParam() % 2 == 1) {
    o.input_min = Eigen::Vector3d(0.2, -0.3, -0.25);
    o.input_max = Eigen::Vector3d(1.2, 0.3, 0.25);
  }
  if (GetParam() >= 2) {
    o.rate = Eigen::Vector3d(5.0, 0.0, 20.0);
    o.input_min.y() = o.input_max.y() = 0.0;
  }
  UpperLayerSolver ceres_solver(o);
  UpperReferenceSolver reference(o);
  int on_bound = 0, different_optimum = 0;
  for (int instance = 0; instance < 25; ++instance) {
    const UpperLayerProblem p = RandomUpperProblem(o, instance % 4, &g);
    UpperLayerSolution a, b;
    ceres_solver.Solve(p, &a);
    reference.Solve(p, &b);
    ASSERT_NE(a.status, SolveStatus::kFailure);
    ASSERT_NE(b.status, SolveStatus::kFailure);
    EXPECT_TRUE(WithinBounds(a.inputs, o));
    EXPECT_TRUE(WithinBounds(b.inputs, o));
    const double ca = UpperCost(o, p, a.inputs), cb = UpperCost(o, p, b.inputs);
    // Ceres is never meaningfully worse than the reference's KKT point.
    EXPECT_LE(ca, cb + 1e-6 * (1.0 + cb)) << "instance " << instance;
    // The wrapped heading makes the cost non-convex: from the same warm start
    // the two may still settle in different local optima, rarely; Ceres'
    // must then be a stationary point of its own (to its function tolerance).
    if (std::abs(ca - cb) > 1e-6 * (1.0 + cb)) {
      ++different_optimum;
      EXPECT_LT(UpperProjectedGradient(o, p, a.inputs).lpNorm<Eigen::Infinity>(),
                1e-2 * (1.0 + ca))
          << "instance " << instance;
      continue;
    }
    for (int k = 0; k < o.nc; ++k) {
      EXPECT_LT((a.inputs[k] - b.inputs[k]).norm(), 2e-3) << "instance " << instance;
      for (int i = 0; i < 3; ++i) {
        on_bound += b.inputs[k][i] <= o.input_min[i] + 1e-9 ||
                    b.inputs[k][i] >= o.input_max[i] - 1e-9;
      }
    }
  }
  EXPECT_LE(different_optimum, 2);
  if (GetParam() % 2 == 1) {
    EXPECT_GT(on_bound, 0) << "no active bound was exercised";
  }
}

INSTANTIATE_TEST_SUITE_P(Seeds, UpperOptimum, ::testing::Range(0, 4));

LowerLayerProblem RandomLowerProblem(const VesselModel& m, const LowerLayerOptions& o,
                                     std::mt19937* g) {
  std::uniform_real_distribution<double> u(0.2, 1.4), v(-0.3, 0.3), r(-0.4, 0.4);
  LowerLayerProblem p;
  p.nu0 = Eigen::Vector3d(u(*g), v(*g), r(*g));
  const Eigen::Vector3d ref(u(*g), v(*g), r(*g));
  p.nu_ref.assign(o.np + 1, ref);
  p.tau_eq = EquilibriumInput(m, ref).cwiseMax(o.input_min).cwiseMin(o.input_max);
  p.warm_start.assign(o.nc, p.tau_eq);
  return p;
}

TEST(LowerOptimum, CeresReachesTheReferenceOptimumForBothPresets) {
  std::mt19937 g(99);
  for (const char* preset : {"paper", "cybership2"}) {
    const VesselModel model = MakeVesselModel(preset);
    LowerLayerOptions o;
    o.input_min = model.tau_min;
    o.input_max = model.tau_max;
    // One RK4 step per period, as the reference solver predicts; 0.25 s keeps
    // the CyberShip's damping within RK4's stability region.
    o.dt_s = std::string(preset) == "paper" ? 2.0 : 0.25;
    LowerLayerSolver ceres_solver(model, o);
    LowerReferenceSolver reference(model, o);
    int on_bound = 0;
    for (int instance = 0; instance < 40; ++instance) {
      const LowerLayerProblem p = RandomLowerProblem(model, o, &g);
      LowerLayerSolution a, b;
      ceres_solver.Solve(p, &a);
      reference.Solve(p, &b);
      ASSERT_NE(a.status, SolveStatus::kFailure);
      ASSERT_NE(b.status, SolveStatus::kFailure);
      const double ca = LowerCost(model, o, p, a.inputs), cb = LowerCost(model, o, p, b.inputs);
      EXPECT_NEAR(ca, cb, 1e-6 * (1.0 + cb)) << preset << " instance " << instance;
      for (int k = 0; k < o.nc; ++k) {
        EXPECT_TRUE((a.inputs[k].array() >= o.input_min.array() - 1e-12).all());
        EXPECT_TRUE((a.inputs[k].array() <= o.input_max.array() + 1e-12).all());
        EXPECT_LT((a.inputs[k] - b.inputs[k]).norm(), 5e-3) << preset << " instance " << instance;
        for (int i = 0; i < 2; ++i) {
          on_bound += b.inputs[k][i] <= o.input_min[i] + 1e-9 ||
                      b.inputs[k][i] >= o.input_max[i] - 1e-9;
        }
      }
    }
    // The paper vessel saturates its thrust for any real speed change.
    EXPECT_GT(on_bound, 0) << preset;
  }
}

}  // namespace
}  // namespace usvdmpc
