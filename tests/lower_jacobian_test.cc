// The lower layer's analytic Jacobian (forward sensitivities through the RK4
// prediction, src/lower_layer.cc) against Ceres' autodiff of the same
// residual functor: recorded problems of the paper vessel at N_p = 5, 10 and
// 20 and of CyberShip II (nonlinear damping, several RK4 steps per lower
// period), at the warm start and away from it. (The slope of |x| at x = 0 is
// not tested: on these hulls every derivative it multiplies vanishes there.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "layers/lower_residuals.h"
#include "support/bench_instances.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {
namespace {

using internal::EvaluateLowerResiduals;
using internal::LowerJacobian;

// tau = the warm start moved by a deterministic offset of up to `spread`
// per component, clamped to the input box (Ceres evaluates there).
std::vector<double> InputsNear(const LowerLayerOptions& o,
                               const LowerLayerProblem& p,
                               double spread,
                               int seed) {
  std::vector<double> tau;
  for (int j = 0; j < o.nc; ++j) {
    for (int a = 0; a < 2; ++a) {
      const double offset = spread * std::sin(1.3 * (seed + 1) + 2.1 * j + 0.7 * a);
      tau.push_back(std::clamp(p.warm_start[j][a] + offset, o.input_min[a], o.input_max[a]));
    }
  }
  return tau;
}

void ExpectSameJacobian(const VesselModel& model,
                        const LowerLayerOptions& o,
                        const LowerLayerProblem& p,
                        const std::vector<double>& tau,
                        const std::string& where) {
  std::vector<double> ra, ja, rb, jb;
  ASSERT_TRUE(EvaluateLowerResiduals(model, o, p, tau, LowerJacobian::kAnalytic, &ra, &ja))
      << where;
  ASSERT_TRUE(EvaluateLowerResiduals(model, o, p, tau, LowerJacobian::kAutodiff, &rb, &jb))
      << where;
  ASSERT_EQ(ra.size(), rb.size());
  ASSERT_EQ(ja.size(), jb.size());
  // The residual values are the same double operations; the derivatives
  // the same sums in another order.
  for (size_t i = 0; i < ra.size(); ++i) EXPECT_EQ(ra[i], rb[i]) << where << " residual " << i;
  const size_t n = tau.size();
  double largest = 0.0;
  for (double v : jb) largest = std::max(largest, std::abs(v));
  ASSERT_GT(largest, 0.0) << where;
  for (size_t i = 0; i < ja.size(); ++i) {
    EXPECT_NEAR(ja[i], jb[i], 1e-11 * (largest + std::abs(jb[i])))
        << where << " row " << i / n << " column " << i % n;
  }
}

void CheckRecorded(const std::string& scenario, int np, int stride) {
  const RecordedProblems r =
      RecordProblems(LoadScenario(std::string(USVDMPC_SOURCE_DIR) + "/experiments/" + scenario), np);
  ASSERT_FALSE(r.lower.empty());
  int checked = 0;
  for (size_t i = 0; i < r.lower.size(); i += static_cast<size_t>(stride)) {
    const LowerLayerProblem& p = r.lower[i];
    const std::string where = scenario + " np " + std::to_string(r.lower_options.np) +
                              ", instance " + std::to_string(i);
    ExpectSameJacobian(r.model, r.lower_options, p, InputsNear(r.lower_options, p, 0.0, 0),
                       where + " (warm start)");
    ExpectSameJacobian(r.model, r.lower_options, p,
                       InputsNear(r.lower_options, p, 0.6, static_cast<int>(i)),
                       where + " (moved)");
    ++checked;
  }
  EXPECT_GT(checked, 10);
}

class LowerJacobianTest : public ::testing::TestWithParam<int> {};

TEST_P(LowerJacobianTest, AnalyticMatchesAutodiffOnPaperProblems) {
  CheckRecorded("paper_faults.json", GetParam(), 13);
}

INSTANTIATE_TEST_SUITE_P(Horizons, LowerJacobianTest, ::testing::Values(5, 10, 20));

// CyberShip II: every damping monomial with |.|, a disturbance force, and
// five RK4 steps per lower period in the prediction.
TEST(LowerJacobianTest, AnalyticMatchesAutodiffOnCyberShipProblems) {
  CheckRecorded("cybership2_faults.json", 0, 11);
}

// A diverging input is a failed evaluation for both (Ceres then shrinks its
// step).
TEST(LowerJacobianTest, NonFiniteInputFailsTheEvaluation) {
  const VesselModel model = MakeVesselModel("paper");
  LowerLayerOptions o;
  LowerLayerProblem p;
  p.nu_ref.assign(o.np + 1, Eigen::Vector3d::Zero());
  p.warm_start.assign(o.nc, Eigen::Vector2d::Zero());
  std::vector<double> tau(2 * o.nc, 0.0), r, j;
  ASSERT_TRUE(EvaluateLowerResiduals(model, o, p, tau, LowerJacobian::kAnalytic, &r, &j));
  tau[3] = std::nan("");
  EXPECT_FALSE(EvaluateLowerResiduals(model, o, p, tau, LowerJacobian::kAnalytic, &r, &j));
  EXPECT_FALSE(EvaluateLowerResiduals(model, o, p, tau, LowerJacobian::kAutodiff, &r, &j));
}

}  // namespace
}  // namespace usvdmpc
