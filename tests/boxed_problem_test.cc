// The outer active set of the Ceres layers (BoxedProblem, src/layer_common.h)
// on small box-constrained least-squares problems whose optimum has some
// coordinates on a bound: from many starts inside the box, including ones
// whose iterates run into a bound mid-pass (the passes Arrival cuts short),
// the solve ends feasible at a first-order (KKT) point.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "layers/layer_common.h"

namespace usvdmpc::internal {
namespace {

constexpr int kN = 4;
constexpr int kM = 6;

// r = A x - b plus one nonlinear residual 2 (x0 x1 - 0.3): the unconstrained
// optimum lies outside [-1, 1]^4 in x0 and x3.
class SmallCost final : public ceres::SizedCostFunction<kM + 1, kN> {
 public:
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const double* x = parameters[0];
    for (int i = 0; i < kM; ++i) {
      residuals[i] = -kB[i];
      for (int j = 0; j < kN; ++j) residuals[i] += kA[i][j] * x[j];
    }
    residuals[kM] = 2.0 * (x[0] * x[1] - 0.3);
    if (jacobians != nullptr && jacobians[0] != nullptr) {
      for (int i = 0; i < kM; ++i) {
        for (int j = 0; j < kN; ++j) jacobians[0][i * kN + j] = kA[i][j];
      }
      double* last = jacobians[0] + kM * kN;
      last[0] = 2.0 * x[1];
      last[1] = 2.0 * x[0];
      last[2] = last[3] = 0.0;
    }
    return true;
  }

  static constexpr double kA[kM][kN] = {{1.0, 0.2, 0.0, 0.1}, {0.0, 1.0, 0.3, 0.0},
                                        {0.1, 0.0, 1.0, 0.2}, {0.0, 0.1, 0.0, 1.0},
                                        {0.5, 0.5, 0.0, 0.0}, {0.0, 0.0, 0.5, 0.5}};
  static constexpr double kB[kM] = {3.0, 0.2, -0.4, -2.5, 1.5, -1.0};
};

// grad f = 2 J^T r with the components that point out of the box at a bound
// zeroed: zero at a KKT point of the box-constrained problem.
double ProjectedGradientNorm(const std::vector<double>& x, double lo, double hi) {
  SmallCost cost;
  double r[kM + 1], jac[(kM + 1) * kN];
  const double* parameters[] = {x.data()};
  double* jacobians[] = {jac};
  cost.Evaluate(parameters, r, jacobians);
  double norm = 0.0;
  for (int j = 0; j < kN; ++j) {
    double g = 0.0;
    for (int i = 0; i <= kM; ++i) g += 2.0 * jac[i * kN + j] * r[i];
    if ((x[j] <= lo && g > 0.0) || (x[j] >= hi && g < 0.0)) g = 0.0;
    norm = std::max(norm, std::abs(g));
  }
  return norm;
}

TEST(BoxedProblemTest, EndsAtAFeasibleKktPointFromEveryStart) {
  ceres::Solver::Options options = LayerSolverOptions(1e-14, 200);
  options.gradient_tolerance = 1e-14;
  options.parameter_tolerance = 1e-14;
  BoxedProblem problem(new SmallCost, std::vector<double>(kN, -1.0),
                       std::vector<double>(kN, 1.0), options);
  int cut_short = 0;
  std::vector<double> first;
  for (int start = 0; start < 40; ++start) {
    double* x = problem.x();
    for (int j = 0; j < kN; ++j) x[j] = 0.95 * std::sin(1.9 * start + 1.3 * j);
    if (start % 4 == 0) {
      // Starting on the optimum's bounds: nothing left to arrive at.
      x[0] = 1.0;
      x[3] = -1.0;
    }
    BoxedProblem::Result result;
    problem.Solve(&result);
    ASSERT_EQ(result.termination, ceres::CONVERGENCE) << "start " << start;
    std::vector<double> end(x, x + kN);
    for (double v : end) {
      EXPECT_GE(v, -1.0);
      EXPECT_LE(v, 1.0);
    }
    EXPECT_LT(ProjectedGradientNorm(end, -1.0, 1.0), 1e-6) << "start " << start;
    // Two coordinates end on a bound, x0 on its upper and x3 on its lower.
    EXPECT_EQ(end[0], 1.0) << "start " << start;
    EXPECT_EQ(end[3], -1.0) << "start " << start;
    if (first.empty()) first = end;
    for (int j = 0; j < kN; ++j) EXPECT_NEAR(end[j], first[j], 1e-7) << "start " << start;
    cut_short += result.arrivals > 0 ? 1 : 0;
  }
  // The starts exercise the passes cut short by a coordinate arriving at a
  // bound, and the ones that are not.
  EXPECT_GT(cut_short, 0);
  EXPECT_LT(cut_short, 40);
}

}  // namespace
}  // namespace usvdmpc::internal
