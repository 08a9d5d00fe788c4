// Each preset's dynamics against derivatives computed by hand from SPEC §4.
#include <cmath>
#include <iomanip>
#include <sstream>

#include <gtest/gtest.h>

#include "usvdmpc/model/vessel.h"

namespace usvdmpc {
namespace {

TEST(VesselTest, PaperPresetMatchesHandDerivative) {
  const VesselModel v = MakeVesselModel("paper");
  // m = 30, I_z = 0.3, lambda = 0.02, gamma = 0.01, C(nu)nu = (-m v r, m u r, 0).
  const Eigen::Vector3d nu(1.2, -0.3, 0.4);
  const Eigen::Vector2d tau(0.5, -0.8);
  const Eigen::Vector3d d = VelocityDerivative<double>(v, nu, tau, Eigen::Vector3d::Zero());
  const double u = 1.2, sway = -0.3, r = 0.4;
  EXPECT_NEAR(d[0], (0.5 + 30 * sway * r) / 30.0, 1e-12);
  EXPECT_NEAR(d[1], (0.02 * -0.8 - 30 * u * r) / 30.0, 1e-12);
  EXPECT_NEAR(d[2], (0.01 * -0.8) / 0.3, 1e-12);
}

TEST(VesselTest, PaperPresetDisturbanceForceEntersDirectly) {
  const VesselModel v = MakeVesselModel("paper");
  const Eigen::Vector3d nu(1.0, 0.0, 0.0);
  const Eigen::Vector3d d =
      VelocityDerivative<double>(v, nu, Eigen::Vector2d::Zero(), Eigen::Vector3d(3.0, -6.0, 0.6));
  EXPECT_NEAR(d[0], 0.1, 1e-12);
  EXPECT_NEAR(d[1], -0.2, 1e-12);
  EXPECT_NEAR(d[2], 2.0, 1e-12);
}

// The full published model, written out from SPEC §4 with its literal
// coefficients, at states where u, v and r are non-zero with both signs and
// every cross term of D(nu) is large against the tolerance.
TEST(VesselTest, CyberShip2MatchesHandDerivative) {
  const VesselModel v = MakeVesselModel("cybership2");
  // M = [[m - X_udot, 0, 0], [0, m - Y_vdot, m x_g], [0, m x_g, I_z - N_rdot]].
  const double m = 23.8, xg = 0.046;
  Eigen::Matrix3d M;
  M << m + 2.0, 0, 0, 0, m + 10.0, m * xg, 0, m * xg, 1.76 + 1.0;
  const double states[][5] = {
      // u, v, r, tau_u, tau_r
      {0.3, 0.05, -0.1, 1.5, 0.2},
      {0.45, -0.12, 0.35, 2.0, 1.5},
      {-0.2, 0.15, 0.25, -1.0, -0.7},
      {-0.5, -0.08, -0.4, 0.5, 1.1},
  };
  for (const auto& st : states) {
    const double u = st[0], sway = st[1], r = st[2], tu = st[3], tr = st[4];
    const double au = std::abs(u), av = std::abs(sway), ar = std::abs(r);
    // Coriolis: c13 = m (x_g r + v) - Y_vdot v; c23 = (m - X_udot) u.
    const double c13 = m * (xg * r + sway) + 10.0 * sway;
    const double c23 = (m + 2.0) * u;
    // Damping, D = [[d11, 0, 0], [0, d22, d23], [0, d32, d33]].
    const double d11 = 0.72253 + 1.32742 * au + 5.86643 * u * u;
    const double d22 = 0.88965 + 36.47287 * av + 0.805 * ar;
    const double d23 = 7.25 + 0.845 * av + 3.45 * ar;
    const double d32 = -0.0313 - 3.95645 * av - 0.13 * ar;
    const double d33 = 1.9 - 0.08 * av + 0.75 * ar;
    const Eigen::Vector3d n(-c13 * r + d11 * u, c23 * r + d22 * sway + d23 * r,
                            c13 * u - c23 * sway + d32 * sway + d33 * r);
    const Eigen::Vector3d expected = M.inverse() * (Eigen::Vector3d(tu, 0.0, tr) - n);
    const Eigen::Vector3d nu(u, sway, r);
    const Eigen::Vector2d tau(tu, tr);
    const Eigen::Vector3d d = VelocityDerivative<double>(v, nu, tau, Eigen::Vector3d::Zero());
    SCOPED_TRACE(testing::Message() << "nu = " << nu.transpose());
    EXPECT_NEAR((d - expected).norm(), 0.0, 1e-12);
    // Each of the six cross terms moves the derivative by far more than the
    // tolerance above, so the comparison checks every one of them.
    for (double VesselModel::*coefficient :
         {&VesselModel::Y_rv, &VesselModel::Y_vr, &VesselModel::Y_rr, &VesselModel::N_vv,
          &VesselModel::N_rv, &VesselModel::N_vr}) {
      VesselModel without = v;
      without.*coefficient = 0.0;
      const Eigen::Vector3d d0 =
          VelocityDerivative<double>(without, nu, tau, Eigen::Vector3d::Zero());
      EXPECT_GT((d - d0).norm(), 1e-4);
    }
  }
  EXPECT_DOUBLE_EQ(v.tau_max[0], 2.0);
  EXPECT_DOUBLE_EQ(v.tau_max[1], 1.5);
}

// Runs the full model with tau held until nu settles (|nu_dot| below 1e-10);
// returns false if it has not settled after max_s seconds.
bool RunToSteadyState(const VesselModel& v, const Eigen::Vector2d& tau, double max_s,
                      VesselState* s) {
  const double h = 0.02;
  for (double t = 0.0; t < max_s; t += h) {
    *s = Rk4FullStep(v, *s, tau, Eigen::Vector3d::Zero(), Eigen::Vector2d::Zero(), h);
    const Eigen::Vector3d nu_dot =
        VelocityDerivative<double>(v, s->nu, tau, Eigen::Vector3d::Zero());
    if (nu_dot.norm() < 1e-10) return true;
  }
  return false;
}

// Steady straight run at full thrust, then full yaw moment held: the
// published model turns on a 1.203 m circle. The model without the six
// sway/yaw cross terms gave 0.895 m, 26% tighter.
TEST(VesselTest, CyberShip2SteadyTurningDiameterIsThePublishedOne) {
  const VesselModel v = MakeVesselModel("cybership2");
  VesselState s;
  ASSERT_TRUE(RunToSteadyState(v, Eigen::Vector2d(2.0, 0.0), 300.0, &s));
  // 0.72253 u + 1.32742 u^2 + 5.86643 u^3 = 2 N.
  const double u_straight = s.nu(0);
  EXPECT_NEAR(u_straight, 0.58, 0.01);
  EXPECT_NEAR(s.nu(1), 0.0, 1e-12);
  EXPECT_NEAR(s.nu(2), 0.0, 1e-12);
  EXPECT_NEAR(EquilibriumInput(v, Eigen::Vector3d(u_straight, 0, 0))(0), 2.0, 1e-8);

  // In the steady turn the v r Coriolis force outweighs the thrust and the hull
  // backs while it spins (nu ~ (-0.28, -0.15, 0.53)); U counts the speed over
  // ground in any direction.
  ASSERT_TRUE(RunToSteadyState(v, Eigen::Vector2d(2.0, 1.5), 600.0, &s));
  const double speed = s.nu.head<2>().norm();
  const double diameter = 2.0 * speed / std::abs(s.nu(2));
  EXPECT_NEAR(diameter, 1.20, 0.012);
  EXPECT_GT(s.nu(2), 0.0);  // positive yaw moment turns to starboard
  auto record = [](const char* key, double value) {
    std::ostringstream text;
    text << std::setprecision(9) << value;
    RecordProperty(key, text.str());
  };
  record("straight_surge_m_s", u_straight);
  record("turn_surge_m_s", s.nu(0));
  record("turn_sway_m_s", s.nu(1));
  record("turn_speed_m_s", speed);
  record("turn_yaw_rate_rad_s", s.nu(2));
  record("turning_diameter_m", diameter);
}

TEST(VesselTest, Rk4IsFourthOrderOnTheCyberShip) {
  // Halving the step divides the one-step error by ~2^5 for a fourth-order
  // method; compare against a fine reference solution.
  const VesselModel v = MakeVesselModel("cybership2");
  VesselState s0;
  s0.pose = Eigen::Vector3d(0, 0, 0.3);
  s0.nu = Eigen::Vector3d(0.8, 0.1, 0.2);
  const Eigen::Vector2d tau(1.0, 0.3), current(0.05, -0.02);
  auto integrate = [&](double h, int steps) {
    VesselState s = s0;
    for (int i = 0; i < steps; ++i) s = Rk4FullStep(v, s, tau, Eigen::Vector3d::Zero(), current, h);
    return s;
  };
  const VesselState exact = integrate(0.5 / 512, 512);
  const double e1 = (integrate(0.5, 1).nu - exact.nu).norm();
  const double e2 = (integrate(0.25, 2).nu - exact.nu).norm();
  EXPECT_GT(e1 / e2, 10.0);
}

TEST(VesselTest, EquilibriumInputHoldsTheVelocity) {
  const VesselModel v = MakeVesselModel("cybership2");
  const Eigen::Vector3d nu_ref(0.6, 0.0, 0.0);
  const Eigen::Vector2d tau = EquilibriumInput(v, nu_ref);
  const Eigen::Vector3d d = VelocityDerivative<double>(v, nu_ref, tau, Eigen::Vector3d::Zero());
  EXPECT_NEAR(d.norm(), 0.0, 1e-10);
  // Paper preset on a straight path: zero.
  EXPECT_NEAR(EquilibriumInput(MakeVesselModel("paper"), Eigen::Vector3d(1, 0, 0)).norm(), 0.0,
              1e-14);
}

TEST(VesselTest, UnknownPresetThrows) {
  EXPECT_THROW(MakeVesselModel("titanic"), std::invalid_argument);
}

}  // namespace
}  // namespace usvdmpc
