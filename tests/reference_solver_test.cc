// Tests of the dense reference solvers (include/usvdmpc/reference_solver.h):
// analytic Jacobians against central differences, first-order optimality
// (projected gradient) and feasibility of the solutions, local optimality
// against random feasible perturbations, and bound activity.
#include "usvdmpc/layers/reference_solver.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "usvdmpc/base/geometry.h"
#include "usvdmpc/layers/upper_layer.h"
#include "layers/upper_residuals.h"

namespace usvdmpc {
namespace {

using Eigen::MatrixXd;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::VectorXd;

// The presets, as the simulation builds them (vessel_test.cc checks them
// against hand-computed derivatives).
VesselModel PaperVessel() { return MakeVesselModel("paper"); }
VesselModel CyberShipVessel() { return MakeVesselModel("cybership2"); }

double Uniform(std::mt19937* rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(*rng);
}

Vector3d RandomVector3(std::mt19937* rng, double scale) {
  return Vector3d(Uniform(rng, -scale, scale), Uniform(rng, -scale, scale),
                  Uniform(rng, -scale, scale));
}

// A random instance of problem F_i in the spirit of the paper: a reference
// line at speed s and heading theta, the vessel off its slot with a heading
// error, neighbours' plans along parallel lines with noise, optionally its
// own assumed trajectory.
UpperLayerProblem RandomUpperProblem(const UpperLayerOptions& o, std::mt19937* rng,
                                     int neighbours, bool use_assumed) {
  UpperLayerProblem p;
  const double theta = Uniform(rng, -kPi, kPi);
  const double speed = Uniform(rng, 0.3, 1.5);
  const Vector2d dir = UnitVector(theta);
  const Vector2d start(Uniform(rng, -5, 5), Uniform(rng, -5, 5));
  auto line = [&](int k, const Vector2d& offset) {
    const Vector2d pos = start + offset + k * o.dt_s * speed * dir;
    return Vector3d(pos(0), pos(1), theta);
  };
  p.z0 = line(0, Vector2d::Zero()) + RandomVector3(rng, 1.5);
  p.z0(2) = WrapAngle(theta + Uniform(rng, -1.2, 1.2));
  p.d_hat = Vector2d(Uniform(rng, -0.1, 0.1), Uniform(rng, -0.1, 0.1));
  p.v_des = Vector3d(speed, 0.0, 0.0);
  for (int k = 0; k <= o.np; ++k) p.z_des.push_back(line(k, Vector2d::Zero()));
  p.use_assumed = use_assumed;
  if (use_assumed) {
    for (int k = 0; k <= o.np; ++k) {
      p.z_assumed.push_back(line(k, Vector2d::Zero()) + RandomVector3(rng, 0.5));
    }
  }
  for (int j = 0; j < neighbours; ++j) {
    UpperNeighbour nb;
    const Vector2d slot(Uniform(rng, -2, 2), Uniform(rng, -2, 2));
    nb.offset_difference = -slot;
    for (int k = 0; k <= o.np; ++k) {
      nb.trajectory.push_back(line(k, slot) + RandomVector3(rng, 0.4));
    }
    p.neighbours.push_back(nb);
  }
  for (int j = 0; j < o.nc; ++j) p.warm_start.push_back(p.v_des + RandomVector3(rng, 0.3));
  return p;
}

UpperLayerOptions RandomUpperOptions(std::mt19937* rng, int np, int nc) {
  UpperLayerOptions o;
  o.np = np;
  o.nc = nc;
  o.dt_s = Uniform(rng, 0.5, 2.0);
  o.frozen_heading = Uniform(rng, 0, 1) < 0.3;
  o.Q = Vector3d(Uniform(rng, 0.5, 2), Uniform(rng, 0.5, 2), Uniform(rng, 0.5, 2));
  o.R = Vector3d(Uniform(rng, 0.5, 2), Uniform(rng, 0.5, 2), Uniform(rng, 0.5, 2));
  o.F = Vector3d(Uniform(rng, 0.5, 2), Uniform(rng, 0.5, 2), Uniform(rng, 0.5, 2));
  o.G = Vector3d(Uniform(rng, 0.5, 2), Uniform(rng, 0.5, 2), Uniform(rng, 0.5, 2));
  o.terminal = Vector3d::Constant(Uniform(rng, 10, 100));
  // Half of the instances get tight boxes, so that bounds become active.
  const double bound = Uniform(rng, 0, 1) < 0.5 ? Uniform(rng, 0.3, 1.0) : 2.0;
  o.input_min = Vector3d::Constant(-bound);
  o.input_max = Vector3d::Constant(bound);
  return o;
}

LowerLayerProblem RandomLowerProblem(const VesselModel& v, const LowerLayerOptions& o,
                                     std::mt19937* rng) {
  LowerLayerProblem p;
  p.nu0 = Vector3d(Uniform(rng, -0.5, 1.5), Uniform(rng, -0.3, 0.3), Uniform(rng, -0.3, 0.3));
  const Vector3d ref(Uniform(rng, -0.5, 1.5), Uniform(rng, -0.2, 0.2), Uniform(rng, -0.2, 0.2));
  for (int k = 0; k <= o.np; ++k) p.nu_ref.push_back(ref + RandomVector3(rng, 0.05));
  p.tau_eq = Vector2d(Uniform(rng, -0.5, 0.5), Uniform(rng, -0.3, 0.3));
  // A disturbance of at most 0.01 L/s^2 (rad/s^2) of acceleration per axis.
  p.tau_d = 0.01 * v.M.diagonal().cwiseProduct(RandomVector3(rng, 1.0));
  for (int j = 0; j < o.nc; ++j) {
    p.warm_start.push_back(Vector2d(Uniform(rng, v.tau_min(0), v.tau_max(0)),
                                    Uniform(rng, v.tau_min(1), v.tau_max(1))));
  }
  return p;
}

LowerLayerOptions LowerOptionsFor(const VesselModel& v, int np, int nc, double dt) {
  LowerLayerOptions o;
  o.np = np;
  o.nc = nc;
  o.dt_s = dt;
  o.input_min = v.tau_min;
  o.input_max = v.tau_max;
  return o;
}

template <typename Vec>
VectorXd Pack(const std::vector<Vec>& inputs) {
  const int m = Vec::RowsAtCompileTime;
  VectorXd x(m * static_cast<int>(inputs.size()));
  for (size_t j = 0; j < inputs.size(); ++j) x.segment<m>(m * static_cast<int>(j)) = inputs[j];
  return x;
}

template <typename Vec>
std::vector<Vec> Unpack(const VectorXd& x) {
  const int m = Vec::RowsAtCompileTime;
  std::vector<Vec> inputs(static_cast<size_t>(x.size() / m));
  for (size_t j = 0; j < inputs.size(); ++j) inputs[j] = x.segment<m>(m * static_cast<int>(j));
  return inputs;
}

// Central differences of a residual function r(x), step h per coordinate.
template <typename Residuals>
MatrixXd CentralDifferenceJacobian(const Residuals& residuals, const VectorXd& x, double h) {
  const VectorXd r0 = residuals(x);
  MatrixXd jac(r0.size(), x.size());
  for (int i = 0; i < x.size(); ++i) {
    VectorXd xp = x, xm = x;
    xp(i) += h;
    xm(i) -= h;
    jac.col(i) = (residuals(xp) - residuals(xm)) / (2.0 * h);
  }
  return jac;
}

// Absolute and relative Jacobian tolerance: central differences with h = 1e-6
// have truncation error O(h^2 |r'''|) ~ 1e-11 and rounding error
// O(eps |r| / h) ~ 1e-9 for |r| <= 10, so 1e-6 (1 + |J_ij|) leaves margin and
// still catches any wrong term (those are O(T) ~ 1).
constexpr double kFdStep = 1e-6;
constexpr double kJacobianTolerance = 1e-6;

void ExpectJacobianNear(const MatrixXd& analytic, const MatrixXd& numeric) {
  ASSERT_EQ(analytic.rows(), numeric.rows());
  ASSERT_EQ(analytic.cols(), numeric.cols());
  for (int i = 0; i < analytic.rows(); ++i) {
    for (int j = 0; j < analytic.cols(); ++j) {
      EXPECT_NEAR(analytic(i, j), numeric(i, j),
                  kJacobianTolerance * (1.0 + std::abs(numeric(i, j))))
          << "entry (" << i << ", " << j << ")";
    }
  }
}

bool WithinBounds(const VectorXd& x, const VectorXd& lo, const VectorXd& hi) {
  return (x.array() >= lo.array()).all() && (x.array() <= hi.array()).all();
}

VectorXd UpperLo(const UpperLayerOptions& o) { return o.input_min.replicate(o.nc, 1); }
VectorXd UpperHi(const UpperLayerOptions& o) { return o.input_max.replicate(o.nc, 1); }
VectorXd LowerLo(const LowerLayerOptions& o) { return o.input_min.replicate(o.nc, 1); }
VectorXd LowerHi(const LowerLayerOptions& o) { return o.input_max.replicate(o.nc, 1); }

// Number of variables exactly at a bound.
int CountAtBounds(const VectorXd& x, const VectorXd& lo, const VectorXd& hi) {
  return static_cast<int>(((x.array() == lo.array()) || (x.array() == hi.array())).count());
}

// --- (1) Jacobians ----------------------------------------------------------

TEST(ReferenceSolverTest, UpperJacobianMatchesCentralDifferences) {
  std::mt19937 rng(11);
  const int sizes[][2] = {{5, 4}, {5, 5}, {7, 3}, {3, 1}, {1, 1}};
  for (int trial = 0; trial < 40; ++trial) {
    const auto& size = sizes[trial % 5];
    UpperLayerOptions o = RandomUpperOptions(&rng, size[0], size[1]);
    o.frozen_heading = trial % 2 == 1;
    const UpperLayerProblem p = RandomUpperProblem(o, &rng, trial % 4, trial % 3 != 0);
    const VectorXd x = Pack(p.warm_start);
    VectorXd r;
    MatrixXd jac;
    UpperReferenceResiduals(o, p, p.warm_start, &r, &jac);
    // 3 Np input, 3 Np per state term, 3 terminal (SPEC §7).
    const int terms = 1 + (p.use_assumed ? 1 : 0) + static_cast<int>(p.neighbours.size());
    ASSERT_EQ(r.size(), 3 * o.np * (1 + terms) + 3);
    const MatrixXd numeric = CentralDifferenceJacobian(
        [&](const VectorXd& xx) {
          VectorXd rr;
          UpperReferenceResiduals(o, p, Unpack<Vector3d>(xx), &rr, nullptr);
          return rr;
        },
        x, kFdStep);
    SCOPED_TRACE(testing::Message() << "trial " << trial);
    ExpectJacobianNear(jac, numeric);
    // The solver's gradient (built from the aggregated sensitivities) is
    // 2 J^T r of the stacked residuals, whose squared norm is the cost.
    const VectorXd g = UpperGradient(o, p, p.warm_start);
    EXPECT_LT((g - 2.0 * jac.transpose() * r).norm(), 1e-10 * (1.0 + g.norm()));
    EXPECT_NEAR(r.squaredNorm(), UpperReferenceCost(o, p, p.warm_start),
                1e-12 * (1.0 + r.squaredNorm()));
  }
}

// The same with the input-rate term W_D on: its Nc rows (u(0) - u_prev first)
// are part of the stacked residual, of the gradient and of the cost.
TEST(ReferenceSolverTest, UpperJacobianWithRateTermMatchesCentralDifferences) {
  std::mt19937 rng(12);
  for (int trial = 0; trial < 20; ++trial) {
    UpperLayerOptions o = RandomUpperOptions(&rng, 4 + trial % 4, 1 + trial % 4);
    o.frozen_heading = trial % 2 == 1;
    // One axis unweighted in a third of the instances (as CS2's sway).
    o.rate = Vector3d(Uniform(&rng, 1, 20), trial % 3 == 0 ? 0.0 : Uniform(&rng, 1, 20),
                      Uniform(&rng, 1, 20));
    UpperLayerProblem p = RandomUpperProblem(o, &rng, trial % 3, trial % 2 == 0);
    p.u_prev = p.v_des + RandomVector3(&rng, 0.5);
    VectorXd r;
    MatrixXd jac;
    UpperReferenceResiduals(o, p, p.warm_start, &r, &jac);
    const int terms = 1 + (p.use_assumed ? 1 : 0) + static_cast<int>(p.neighbours.size());
    ASSERT_EQ(r.size(), 3 * o.np * (1 + terms) + 3 + 3 * o.nc);
    ASSERT_EQ(r.size(), UpperResidualCount(o.np, o.nc, p.use_assumed,
                                           static_cast<int>(p.neighbours.size()), true));
    const MatrixXd numeric = CentralDifferenceJacobian(
        [&](const VectorXd& xx) {
          VectorXd rr;
          UpperReferenceResiduals(o, p, Unpack<Vector3d>(xx), &rr, nullptr);
          return rr;
        },
        Pack(p.warm_start), kFdStep);
    SCOPED_TRACE(testing::Message() << "trial " << trial);
    ExpectJacobianNear(jac, numeric);
    const VectorXd g = UpperGradient(o, p, p.warm_start);
    EXPECT_LT((g - 2.0 * jac.transpose() * r).norm(), 1e-10 * (1.0 + g.norm()));
    EXPECT_NEAR(r.squaredNorm(), UpperReferenceCost(o, p, p.warm_start),
                1e-12 * (1.0 + r.squaredNorm()));
    // Inputs all equal to u_prev cost nothing extra; shifting all of them by
    // d on surge costs exactly W_D(0) d^2 extra (only u(0) - u_prev differs).
    UpperLayerOptions no_rate = o;
    no_rate.rate.setZero();
    const std::vector<Vector3d> held(o.nc, p.u_prev);
    const std::vector<Vector3d> shifted(o.nc, p.u_prev + Vector3d(0.1, 0, 0));
    EXPECT_NEAR(UpperReferenceCost(o, p, held), UpperReferenceCost(no_rate, p, held), 1e-12);
    EXPECT_NEAR(UpperReferenceCost(o, p, shifted) - UpperReferenceCost(no_rate, p, shifted),
                o.rate(0) * 0.01, 1e-9);
  }
}

// The exact Hessians behind the Newton steps (Gauss-Newton part plus the
// adjoint second-order term) against central differences of the analytic
// gradients, same step and tolerance scaled by the gradient's size.
TEST(ReferenceSolverTest, UpperHessianMatchesDifferencedGradient) {
  std::mt19937 rng(14);
  for (int trial = 0; trial < 20; ++trial) {
    UpperLayerOptions o = RandomUpperOptions(&rng, trial % 2 == 0 ? 5 : 6, 4 - trial % 3);
    o.frozen_heading = trial % 4 == 3;
    const UpperLayerProblem p = RandomUpperProblem(o, &rng, trial % 3, trial % 2 == 0);
    const MatrixXd numeric = CentralDifferenceJacobian(
        [&](const VectorXd& xx) { return UpperGradient(o, p, Unpack<Vector3d>(xx)); },
        Pack(p.warm_start), kFdStep);
    SCOPED_TRACE(testing::Message() << "trial " << trial);
    ExpectJacobianNear(UpperHessian(o, p, p.warm_start), numeric);
  }
}

TEST(ReferenceSolverTest, LowerHessianMatchesDifferencedGradient) {
  std::mt19937 rng(15);
  for (const VesselModel& v : {PaperVessel(), CyberShipVessel()}) {
    for (int trial = 0; trial < 10; ++trial) {
      const double dt = v.name == "paper" ? 2.0 : 0.3;
      const LowerLayerOptions o = LowerOptionsFor(v, 5, trial % 2 == 0 ? 4 : 5, dt);
      const LowerLayerProblem p = RandomLowerProblem(v, o, &rng);
      const MatrixXd numeric = CentralDifferenceJacobian(
          [&](const VectorXd& xx) { return LowerGradient(v, o, p, Unpack<Vector2d>(xx)); },
          Pack(p.warm_start), kFdStep);
      SCOPED_TRACE(testing::Message() << v.name << " trial " << trial);
      ExpectJacobianNear(LowerHessian(v, o, p, p.warm_start), numeric);
    }
  }
}

TEST(ReferenceSolverTest, CoriolisAndDampingJacobianMatchesCentralDifferences) {
  std::mt19937 rng(12);
  for (const VesselModel& v : {PaperVessel(), CyberShipVessel()}) {
    for (int trial = 0; trial < 20; ++trial) {
      // Away from 0 in every component, where |.| has its kink.
      Vector3d nu = RandomVector3(&rng, 2.0);
      for (int i = 0; i < 3; ++i) {
        if (std::abs(nu(i)) < 1e-3) nu(i) = 0.1;
      }
      const MatrixXd numeric = CentralDifferenceJacobian(
          [&](const VectorXd& n) {
            return VectorXd(CoriolisAndDamping<double>(v, Vector3d(n)));
          },
          VectorXd(nu), kFdStep);
      SCOPED_TRACE(testing::Message() << v.name << " trial " << trial);
      ExpectJacobianNear(CoriolisAndDampingJacobian(v, nu), numeric);
    }
  }
}

TEST(ReferenceSolverTest, LowerJacobianMatchesCentralDifferences) {
  std::mt19937 rng(13);
  const int sizes[][2] = {{5, 4}, {5, 5}, {8, 3}, {1, 1}};
  for (const VesselModel& v : {PaperVessel(), CyberShipVessel()}) {
    for (int trial = 0; trial < 20; ++trial) {
      const auto& size = sizes[trial % 4];
      // CyberShip II runs at a faster lower-layer rate (its damping time
      // constants are ~1 s), the paper vessel at the paper's T = 2 s.
      const double dt = v.name == "paper" ? 2.0 : 0.2;
      const LowerLayerOptions o = LowerOptionsFor(v, size[0], size[1], dt);
      const LowerLayerProblem p = RandomLowerProblem(v, o, &rng);
      VectorXd r;
      MatrixXd jac;
      LowerReferenceResiduals(v, o, p, p.warm_start, &r, &jac);
      ASSERT_EQ(r.size(), 5 * o.np);
      const MatrixXd numeric = CentralDifferenceJacobian(
          [&](const VectorXd& xx) {
            VectorXd rr;
            LowerReferenceResiduals(v, o, p, Unpack<Vector2d>(xx), &rr, nullptr);
            return rr;
          },
          Pack(p.warm_start), kFdStep);
      SCOPED_TRACE(testing::Message() << v.name << " trial " << trial);
      ExpectJacobianNear(jac, numeric);
      const VectorXd g = LowerGradient(v, o, p, p.warm_start);
      EXPECT_LT((g - 2.0 * jac.transpose() * r).norm(), 1e-10 * (1.0 + g.norm()));
      EXPECT_NEAR(r.squaredNorm(), LowerReferenceCost(v, o, p, p.warm_start),
                  1e-12 * (1.0 + r.squaredNorm()));
    }
  }
}

TEST(ReferenceSolverTest, LowerPredictionIsTheVesselRk4Step) {
  // The residuals must predict with exactly the vessel's RK4 step.
  const VesselModel v = CyberShipVessel();
  const LowerLayerOptions o = LowerOptionsFor(v, 3, 2, 0.3);
  LowerLayerProblem p;
  p.nu0 = Vector3d(0.4, -0.05, 0.1);
  p.nu_ref.assign(4, Vector3d::Zero());
  p.tau_d = Vector3d(0.1, 0.0, -0.05);
  const std::vector<Vector2d> tau = {Vector2d(1.0, 0.3), Vector2d(-0.5, 0.2)};
  VectorXd r;
  LowerReferenceResiduals(v, o, p, tau, &r, nullptr);
  Vector3d nu = p.nu0;
  for (int k = 0; k < 3; ++k) {
    nu = Rk4VelocityStep<double>(v, nu, tau[std::min(k, 1)], p.tau_d, o.dt_s);
    EXPECT_LT((r.segment<3>(3 * k) - nu).norm(), 1e-14);  // Q = I, nu_ref = 0
  }
}

// --- (2) optimality and feasibility -----------------------------------------

// Tolerance on the projected gradient of a converged solve: the solver stops
// at 1e-10 or after the Newton step whose predicted relative decrease is
// below 1e-12; over 4000 random instances the worst |pg|_inf / (1 + f) seen
// was 2e-10, so 1e-8 (1 + f) leaves a 50x margin and is still far below
// anything a non-optimal point shows (O(1)).
double ProjectedGradientTolerance(double cost) { return 1e-8 * (1.0 + cost); }

TEST(ReferenceSolverTest, UpperSolutionsAreKktPointsWithinBounds) {
  std::mt19937 rng(21);
  int with_active_bounds = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const UpperLayerOptions o = RandomUpperOptions(&rng, trial % 5 == 0 ? 7 : 5, 4);
    const UpperLayerProblem p = RandomUpperProblem(o, &rng, trial % 4, trial % 2 == 0);
    UpperReferenceSolver solver(o);
    UpperLayerSolution s;
    solver.Solve(p, &s);
    SCOPED_TRACE(testing::Message() << "trial " << trial);
    ASSERT_EQ(s.status, SolveStatus::kConverged);
    ASSERT_EQ(s.inputs.size(), static_cast<size_t>(o.nc));
    ASSERT_EQ(s.trajectory.size(), static_cast<size_t>(o.np + 1));
    const VectorXd x = Pack(s.inputs);
    EXPECT_TRUE(WithinBounds(x, UpperLo(o), UpperHi(o)));
    const VectorXd pg = UpperProjectedGradient(o, p, s.inputs);
    EXPECT_LT(pg.lpNorm<Eigen::Infinity>(), ProjectedGradientTolerance(s.cost));
    EXPECT_NEAR(s.cost, UpperReferenceCost(o, p, s.inputs), 1e-12 * (1.0 + s.cost));
    EXPECT_EQ(s.trajectory[0], p.z0);
    EXPECT_GT(s.iterations, 0);
    EXPECT_GE(s.solve_us, 0.0);
    const Vector3d e = s.trajectory[o.np] - p.z_des[o.np];
    EXPECT_NEAR(s.terminal_residual,
                o.terminal.cwiseSqrt()
                    .cwiseProduct(Vector3d(e(0), e(1), WrapAngle(e(2))))
                    .norm(),
                1e-12);
    if (CountAtBounds(x, UpperLo(o), UpperHi(o)) > 0) ++with_active_bounds;
  }
  // The instance family must exercise the active-set logic.
  EXPECT_GT(with_active_bounds, 40);
}

TEST(ReferenceSolverTest, LowerSolutionsAreKktPointsWithinBounds) {
  std::mt19937 rng(22);
  int with_active_bounds = 0;
  for (const VesselModel& v : {PaperVessel(), CyberShipVessel()}) {
    for (int trial = 0; trial < 100; ++trial) {
      const double dt = v.name == "paper" ? 2.0 : 0.5;
      LowerLayerOptions o = LowerOptionsFor(v, 5, trial % 3 == 0 ? 5 : 4, dt);
      // A heavy velocity weight on half the instances saturates the inputs.
      if (trial % 2 == 1) o.Q = Vector3d::Constant(100.0);
      const LowerLayerProblem p = RandomLowerProblem(v, o, &rng);
      LowerReferenceSolver solver(v, o);
      LowerLayerSolution s;
      solver.Solve(p, &s);
      SCOPED_TRACE(testing::Message() << v.name << " trial " << trial);
      ASSERT_EQ(s.status, SolveStatus::kConverged);
      ASSERT_EQ(s.inputs.size(), static_cast<size_t>(o.nc));
      ASSERT_EQ(s.trajectory.size(), static_cast<size_t>(o.np + 1));
      const VectorXd x = Pack(s.inputs);
      EXPECT_TRUE(WithinBounds(x, LowerLo(o), LowerHi(o)));
      const VectorXd pg = LowerProjectedGradient(v, o, p, s.inputs);
      EXPECT_LT(pg.lpNorm<Eigen::Infinity>(), ProjectedGradientTolerance(s.cost));
      EXPECT_NEAR(s.cost, LowerReferenceCost(v, o, p, s.inputs), 1e-12 * (1.0 + s.cost));
      EXPECT_EQ(s.trajectory[0], p.nu0);
      if (CountAtBounds(x, LowerLo(o), LowerHi(o)) > 0) ++with_active_bounds;
    }
  }
  EXPECT_GT(with_active_bounds, 20);
}

// With frozen heading the prediction is affine in the inputs, so without
// binding bounds the problem is linear least squares: compare with an
// independent dense QR solve of J x = J x0 - r(x0).
TEST(ReferenceSolverTest, UpperFrozenHeadingMatchesLinearLeastSquares) {
  std::mt19937 rng(23);
  for (int trial = 0; trial < 20; ++trial) {
    UpperLayerOptions o = RandomUpperOptions(&rng, 5, 4);
    o.frozen_heading = true;
    o.input_min = Vector3d::Constant(-1e6);
    o.input_max = Vector3d::Constant(1e6);
    UpperLayerProblem p = RandomUpperProblem(o, &rng, trial % 3, trial % 2 == 0);
    // Keep the heading errors far from the wrap at +-pi (there the cost is
    // only piecewise quadratic).
    p.z0(2) = p.z_des[0](2);
    const VectorXd x0 = Pack(p.warm_start);
    VectorXd r;
    MatrixXd jac;
    UpperReferenceResiduals(o, p, p.warm_start, &r, &jac);
    const VectorXd x_ls = jac.colPivHouseholderQr().solve(jac * x0 - r);
    UpperReferenceSolver solver(o);
    UpperLayerSolution s;
    solver.Solve(p, &s);
    ASSERT_EQ(s.status, SolveStatus::kConverged);
    EXPECT_LT((Pack(s.inputs) - x_ls).lpNorm<Eigen::Infinity>(), 1e-9) << "trial " << trial;
  }
}

// Solves from very different warm starts agree (on the convex frozen-heading
// problem the optimum is unique, bounds or not).
TEST(ReferenceSolverTest, UpperOptimumIndependentOfWarmStart) {
  std::mt19937 rng(24);
  for (int trial = 0; trial < 20; ++trial) {
    UpperLayerOptions o = RandomUpperOptions(&rng, 5, 4);
    o.frozen_heading = true;
    UpperLayerProblem p = RandomUpperProblem(o, &rng, 2, true);
    p.z0(2) = p.z_des[0](2);
    UpperReferenceSolver solver(o);
    UpperLayerSolution a, b;
    solver.Solve(p, &a);
    // A corner of the (u, v) box; the yaw rate stays 0 so that the headings
    // stay in the basin where the wrapped cost is convex.
    for (Vector3d& u : p.warm_start) u = Vector3d(o.input_max(0), o.input_min(1), 0.0);
    solver.Solve(p, &b);
    EXPECT_LT((Pack(a.inputs) - Pack(b.inputs)).lpNorm<Eigen::Infinity>(), 1e-8)
        << "trial " << trial;
  }
}

// --- (3) no feasible perturbation does better -------------------------------

template <typename CostFn>
void ExpectNoBetterFeasiblePoint(const CostFn& cost, const VectorXd& x_star,
                                 const VectorXd& lo, const VectorXd& hi, std::mt19937* rng) {
  const double f_star = cost(x_star);
  // Rounding allowance for comparing two cost evaluations.
  const double slack = 1e-12 * (1.0 + f_star);
  for (double scale : {1e-5, 1e-3, 1e-1, 0.5}) {
    for (int sample = 0; sample < 200; ++sample) {
      VectorXd x = x_star;
      for (int i = 0; i < x.size(); ++i) x(i) += Uniform(rng, -scale, scale);
      x = x.cwiseMax(lo).cwiseMin(hi);
      EXPECT_GE(cost(x), f_star - slack) << "scale " << scale;
    }
    // Coordinate moves in both directions.
    for (int i = 0; i < x_star.size(); ++i) {
      for (double sign : {-1.0, 1.0}) {
        VectorXd x = x_star;
        x(i) += sign * scale;
        x = x.cwiseMax(lo).cwiseMin(hi);
        EXPECT_GE(cost(x), f_star - slack) << "coordinate " << i << " scale " << scale;
      }
    }
  }
}

TEST(ReferenceSolverTest, UpperNoFeasiblePerturbationLowersCost) {
  std::mt19937 rng(31);
  for (int trial = 0; trial < 20; ++trial) {
    const UpperLayerOptions o = RandomUpperOptions(&rng, 5, 4);
    const UpperLayerProblem p = RandomUpperProblem(o, &rng, trial % 3, trial % 2 == 0);
    UpperReferenceSolver solver(o);
    UpperLayerSolution s;
    solver.Solve(p, &s);
    SCOPED_TRACE(testing::Message() << "trial " << trial);
    ExpectNoBetterFeasiblePoint(
        [&](const VectorXd& x) { return UpperReferenceCost(o, p, Unpack<Vector3d>(x)); },
        Pack(s.inputs), UpperLo(o), UpperHi(o), &rng);
  }
}

TEST(ReferenceSolverTest, LowerNoFeasiblePerturbationLowersCost) {
  std::mt19937 rng(32);
  for (const VesselModel& v : {PaperVessel(), CyberShipVessel()}) {
    for (int trial = 0; trial < 10; ++trial) {
      const LowerLayerOptions o = LowerOptionsFor(v, 5, 4, v.name == "paper" ? 2.0 : 0.5);
      const LowerLayerProblem p = RandomLowerProblem(v, o, &rng);
      LowerReferenceSolver solver(v, o);
      LowerLayerSolution s;
      solver.Solve(p, &s);
      SCOPED_TRACE(testing::Message() << v.name << " trial " << trial);
      ExpectNoBetterFeasiblePoint(
          [&](const VectorXd& x) { return LowerReferenceCost(v, o, p, Unpack<Vector2d>(x)); },
          Pack(s.inputs), LowerLo(o), LowerHi(o), &rng);
    }
  }
}

// --- (4) a bound the unconstrained optimum violates is active ----------------

TEST(ReferenceSolverTest, UpperEndsOnViolatedSurgeBound) {
  // Vessel 1.5 L behind its reference, which moves at 1 L/s: catching up asks
  // for surge > 1 early in the horizon. With input_max(surge) = 0.9 every
  // surge input must end on the bound.
  UpperLayerOptions o;
  UpperLayerProblem p;
  p.z0 = Vector3d(-1.5, 0.0, 0.0);
  p.v_des = Vector3d(1.0, 0.0, 0.0);
  for (int k = 0; k <= o.np; ++k) p.z_des.push_back(Vector3d(k * o.dt_s, 0.0, 0.0));
  p.warm_start.assign(o.nc, Vector3d(0.5, 0.0, 0.0));

  UpperReferenceSolver wide(o);
  UpperLayerSolution free_solution;
  wide.Solve(p, &free_solution);
  ASSERT_EQ(free_solution.status, SolveStatus::kConverged);
  ASSERT_GT(free_solution.inputs[0](0), 0.9);  // the bound below is violated

  o.input_max(0) = 0.9;
  UpperReferenceSolver tight(o);
  UpperLayerSolution s;
  tight.Solve(p, &s);
  ASSERT_EQ(s.status, SolveStatus::kConverged);
  EXPECT_EQ(s.inputs[0](0), 0.9);  // exactly on the bound
  const VectorXd g = UpperGradient(o, p, s.inputs);
  EXPECT_LT(g(0), 0.0);  // the cost still pulls outward: the bound is active
  EXPECT_LT(UpperProjectedGradient(o, p, s.inputs).lpNorm<Eigen::Infinity>(), 1e-8);
  EXPECT_GT(s.cost, free_solution.cost);
}

TEST(ReferenceSolverTest, LowerEndsOnThrustBound) {
  // Paper vessel at 1 L/s asked to reach 1.5 L/s: with m = 30 and T = 2 s the
  // surge gain per step is at most T/m ~ 0.067 at full thrust, so the
  // unconstrained optimum wants tau_u > 1 and the solution sits at +1.
  const VesselModel v = PaperVessel();
  LowerLayerOptions o = LowerOptionsFor(v, 5, 4, 2.0);
  o.Q = Vector3d::Constant(100.0);  // velocity error dominates the effort
  LowerLayerProblem p;
  p.nu0 = Vector3d(1.0, 0.0, 0.0);
  p.nu_ref.assign(o.np + 1, Vector3d(1.5, 0.0, 0.0));
  p.warm_start.assign(o.nc, Vector2d::Zero());

  LowerLayerOptions wide_options = o;
  wide_options.input_min = Vector2d::Constant(-1e3);
  wide_options.input_max = Vector2d::Constant(1e3);
  LowerReferenceSolver wide(v, wide_options);
  LowerLayerSolution free_solution;
  wide.Solve(p, &free_solution);
  ASSERT_EQ(free_solution.status, SolveStatus::kConverged);
  ASSERT_GT(free_solution.inputs[0](0), 1.0);

  LowerReferenceSolver solver(v, o);
  LowerLayerSolution s;
  solver.Solve(p, &s);
  ASSERT_EQ(s.status, SolveStatus::kConverged);
  EXPECT_EQ(s.inputs[0](0), 1.0);
  EXPECT_LT(LowerGradient(v, o, p, s.inputs)(0), 0.0);
  EXPECT_LT(LowerProjectedGradient(v, o, p, s.inputs).lpNorm<Eigen::Infinity>(), 1e-8);
}

// A warm start outside the box is clamped; a short one is padded.
TEST(ReferenceSolverTest, WarmStartIsClampedAndPadded) {
  UpperLayerOptions o;
  UpperLayerProblem p;
  p.z0 = Vector3d(0.0, 0.5, 0.3);
  p.v_des = Vector3d(1.0, 0.0, 0.0);
  for (int k = 0; k <= o.np; ++k) p.z_des.push_back(Vector3d(k * o.dt_s, 0.0, 0.0));
  p.warm_start = {Vector3d(10.0, -10.0, 10.0)};
  UpperReferenceSolver solver(o);
  UpperLayerSolution s;
  solver.Solve(p, &s);
  EXPECT_EQ(s.status, SolveStatus::kConverged);
  EXPECT_TRUE(WithinBounds(Pack(s.inputs), UpperLo(o), UpperHi(o)));
  EXPECT_LT(UpperProjectedGradient(o, p, s.inputs).lpNorm<Eigen::Infinity>(), 1e-8);
}

TEST(ReferenceSolverTest, NonFiniteDataIsAFailureNotACrash) {
  UpperLayerOptions o;
  UpperLayerProblem p;
  p.z0 = Vector3d(std::nan(""), 0.0, 0.0);
  p.v_des = Vector3d(1.0, 0.0, 0.0);
  p.z_des.assign(o.np + 1, Vector3d::Zero());
  p.warm_start.assign(o.nc, Vector3d(1.0, 0.0, 0.0));
  UpperReferenceSolver solver(o);
  UpperLayerSolution s;
  solver.Solve(p, &s);
  EXPECT_EQ(s.status, SolveStatus::kFailure);
  ASSERT_EQ(s.inputs.size(), static_cast<size_t>(o.nc));
  EXPECT_EQ(s.inputs[0], Vector3d(1.0, 0.0, 0.0));  // the warm start

  const VesselModel v = PaperVessel();
  LowerLayerOptions lo = LowerOptionsFor(v, 5, 4, 2.0);
  LowerLayerProblem lp;
  lp.nu0 = Vector3d(std::nan(""), 0.0, 0.0);
  lp.nu_ref.assign(lo.np + 1, Vector3d::Zero());
  LowerReferenceSolver lower(v, lo);
  LowerLayerSolution ls;
  lower.Solve(lp, &ls);
  EXPECT_EQ(ls.status, SolveStatus::kFailure);
}

TEST(ReferenceSolverTest, ShortDataIsRejected) {
  UpperLayerOptions o;
  UpperLayerProblem p;
  p.z_des.assign(o.np, Vector3d::Zero());  // one short
  UpperReferenceSolver solver(o);
  UpperLayerSolution s;
  EXPECT_THROW(solver.Solve(p, &s), std::invalid_argument);
  const VesselModel v = PaperVessel();
  LowerReferenceSolver lower(v, LowerOptionsFor(v, 5, 4, 2.0));
  LowerLayerProblem lp;
  LowerLayerSolution ls;
  EXPECT_THROW(lower.Solve(lp, &ls), std::invalid_argument);
}

}  // namespace
}  // namespace usvdmpc
