// The upper layer's analytic Jacobian (forward sensitivities through the
// rollout, src/upper_layer.cc) against Ceres' autodiff of the same residual
// functor, on recorded paper problems at N_p = 5, 10 and 20: nonlinear and
// frozen-heading kinematics, with and without the assumed-state and rate
// terms, zero to three neighbours, at the warm start and away from it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "support/bench_instances.h"
#include "layers/upper_residuals.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/layers/upper_layer.h"

namespace usvdmpc {
namespace {

using internal::EvaluateUpperResiduals;
using internal::UpperJacobian;

// u = the warm start moved by a deterministic, instance-dependent offset of
// up to `spread` per component (clamped to the input box: Ceres evaluates
// there).
std::vector<double> InputsNear(const UpperLayerOptions& o,
                               const UpperLayerProblem& p,
                               double spread,
                               int seed) {
  std::vector<double> u;
  for (int j = 0; j < o.nc; ++j) {
    for (int a = 0; a < 3; ++a) {
      const double offset = spread * std::sin(1.7 * (seed + 1) + 2.3 * j + 0.9 * a);
      u.push_back(std::clamp(p.warm_start[j][a] + offset, o.input_min[a], o.input_max[a]));
    }
  }
  return u;
}

void ExpectSameJacobian(const UpperLayerOptions& o,
                        const UpperLayerProblem& p,
                        const std::vector<double>& u,
                        const std::string& where) {
  std::vector<double> ra, ja, rb, jb;
  ASSERT_TRUE(EvaluateUpperResiduals(o, p, u, UpperJacobian::kAnalytic, &ra, &ja)) << where;
  ASSERT_TRUE(EvaluateUpperResiduals(o, p, u, UpperJacobian::kAutodiff, &rb, &jb)) << where;
  ASSERT_EQ(ra.size(), rb.size());
  ASSERT_EQ(ja.size(), jb.size());
  // The same double operations give the values; the derivatives are the
  // same sums in another order.
  for (size_t i = 0; i < ra.size(); ++i) EXPECT_EQ(ra[i], rb[i]) << where << " residual " << i;
  const size_t n = u.size();
  for (size_t i = 0; i < ja.size(); ++i) {
    EXPECT_NEAR(ja[i], jb[i], 1e-11 * (1.0 + std::abs(jb[i])))
        << where << " row " << i / n << " column " << i % n;
  }
}

class UpperJacobianTest : public ::testing::TestWithParam<int> {};

TEST_P(UpperJacobianTest, AnalyticMatchesAutodiffOnPaperProblems) {
  const int np = GetParam();
  const RecordedProblems r = RecordProblems(
      LoadScenario(std::string(USVDMPC_SOURCE_DIR) + "/experiments/paper_faults.json"), np);
  int checked = 0;
  for (int neighbours : {0, 1, 3}) {
    const std::vector<UpperLayerProblem> instances = UpperBenchInstances(r, neighbours, 11);
    for (size_t i = 0; i < instances.size(); i += 17) {
      for (int variant = 0; variant < 4; ++variant) {
        UpperLayerOptions o = r.upper_options;
        UpperLayerProblem p = instances[i];
        o.frozen_heading = variant == 1;
        if (variant == 2) o.rate = Eigen::Vector3d(0.5, 1.0, 2.0);
        if (variant == 3) {
          p.use_assumed = false;
          o.Q = Eigen::Vector3d(2.0, 0.5, 3.0);
        }
        const std::string where = "np " + std::to_string(np) + ", neighbours " +
                                  std::to_string(neighbours) + ", instance " +
                                  std::to_string(i) + ", variant " + std::to_string(variant);
        ExpectSameJacobian(o, p, InputsNear(o, p, 0.0, 0), where + " (warm start)");
        ExpectSameJacobian(o, p, InputsNear(o, p, 0.8, static_cast<int>(i)), where + " (moved)");
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 40);
}

INSTANTIATE_TEST_SUITE_P(Horizons, UpperJacobianTest, ::testing::Values(5, 10, 20));

// A diverging input is a failed evaluation for both (Ceres then shrinks its
// step).
TEST(UpperJacobianTest, NonFiniteInputFailsTheEvaluation) {
  UpperLayerOptions o;
  UpperLayerProblem p;
  p.z_des.assign(o.np + 1, Eigen::Vector3d::Zero());
  p.warm_start.assign(o.nc, Eigen::Vector3d::Zero());
  std::vector<double> u(3 * o.nc, 0.0), r, j;
  ASSERT_TRUE(EvaluateUpperResiduals(o, p, u, UpperJacobian::kAnalytic, &r, &j));
  u[4] = std::nan("");
  EXPECT_FALSE(EvaluateUpperResiduals(o, p, u, UpperJacobian::kAnalytic, &r, &j));
  EXPECT_FALSE(EvaluateUpperResiduals(o, p, u, UpperJacobian::kAutodiff, &r, &j));
}

}  // namespace
}  // namespace usvdmpc
