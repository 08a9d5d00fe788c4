#include "usvdmpc/model/vessel.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <stdexcept>

#include "usvdmpc/base/geometry.h"

namespace usvdmpc {

void VesselModel::Finalize() {
  // M = M_RB + M_A for a vessel symmetric about its centre line.
  M.setZero();
  M(0, 0) = m - X_udot;
  M(1, 1) = m - Y_vdot;
  M(1, 2) = m * x_g - Y_rdot;
  M(2, 1) = m * x_g - N_vdot;
  M(2, 2) = I_z - N_rdot;
  M_inv = M.inverse();
  // Steady straight-line surge: d11(u) u = B(0,0) tau_u,max, by bisection
  // (d11(u) u grows with u for the presets' damping).
  const auto drag = [this](double u) { return (-X_u - X_uu * std::abs(u) - X_uuu * u * u) * u; };
  const double thrust = B(0, 0) * tau_max(0);
  if (drag(1e3) < thrust) {
    max_steady_speed = std::numeric_limits<double>::infinity();
  } else {
    double lo = 0.0, hi = 1e3;
    for (int i = 0; i < 200; ++i) {
      const double mid = 0.5 * (lo + hi);
      (drag(mid) < thrust ? lo : hi) = mid;
    }
    max_steady_speed = 0.5 * (lo + hi);
  }
}

bool SameDynamics(const VesselModel& a, const VesselModel& b) {
  const double ca[] = {a.m, a.I_z, a.x_g, a.X_udot, a.Y_vdot, a.Y_rdot, a.N_vdot, a.N_rdot, a.X_u,
                       a.X_uu, a.X_uuu, a.Y_v, a.Y_vv, a.Y_rv, a.Y_r, a.Y_vr, a.Y_rr, a.N_v,
                       a.N_vv, a.N_rv, a.N_r, a.N_vr, a.N_rr, a.max_prediction_step_s};
  const double cb[] = {b.m, b.I_z, b.x_g, b.X_udot, b.Y_vdot, b.Y_rdot, b.N_vdot, b.N_rdot, b.X_u,
                       b.X_uu, b.X_uuu, b.Y_v, b.Y_vv, b.Y_rv, b.Y_r, b.Y_vr, b.Y_rr, b.N_v,
                       b.N_vv, b.N_rv, b.N_r, b.N_vr, b.N_rr, b.max_prediction_step_s};
  return std::equal(std::begin(ca), std::end(ca), std::begin(cb)) && a.B == b.B &&
         a.tau_min == b.tau_min && a.tau_max == b.tau_max;
}

VesselModel PerturbedModel(const VesselModel& model, const ModelPerturbation& e) {
  VesselModel v = model;
  const double mass = 1.0 + e.mass, inertia = 1.0 + e.inertia, damping = 1.0 + e.damping;
  v.m *= mass;
  v.X_udot *= mass;
  v.Y_vdot *= mass;
  v.Y_rdot *= mass;
  v.N_vdot *= mass;
  v.I_z *= inertia;
  v.N_rdot *= inertia;
  for (double* d : {&v.X_u, &v.X_uu, &v.X_uuu, &v.Y_v, &v.Y_vv, &v.Y_rv, &v.Y_r, &v.Y_vr, &v.Y_rr,
                    &v.N_v, &v.N_vv, &v.N_rv, &v.N_r, &v.N_vr, &v.N_rr}) {
    *d *= damping;
  }
  if (e.mass != 0.0 || e.inertia != 0.0 || e.damping != 0.0) v.name += " (perturbed)";
  v.Finalize();
  return v;
}

bool IsKnownVesselPreset(const std::string& preset) {
  return preset == "paper" || preset == "cybership2";
}

VesselModel MakeVesselModel(const std::string& preset) {
  VesselModel v;
  v.name = preset;
  if (preset == "paper") {
    // Yang et al. 2023, §5.1: m = 30, E_z = 0.3, lambda = 0.02, gamma = 0.01,
    // no damping or added mass; thrust and rudder bounded by 1.
    v.m = 30.0;
    v.I_z = 0.3;
    v.B << 1.0, 0.0, 0.0, 0.02, 0.0, 0.01;
    v.tau_min = Eigen::Vector2d::Constant(-1.0);
    v.tau_max = Eigen::Vector2d::Constant(1.0);
    // Undamped: holding a turn would take tau_r ~ 1200 u r, far outside
    // |tau_r| <= 1, and that pull dominates the cost; zero is the steady
    // input on a straight path and tracks the command best (README, "The
    // lower layer's tau_eq").
    v.input_reference = InputReference::kZero;
  } else if (preset == "cybership2") {
    // CyberShip II (Skjetne, Smogeli, Fossen 2004), underactuated: surge
    // force and yaw moment only.
    v.m = 23.8;
    v.I_z = 1.76;
    v.x_g = 0.046;
    v.X_udot = -2.0;
    v.Y_vdot = -10.0;
    v.N_rdot = -1.0;
    // Damping exactly as published (SPEC §4), including the six cross terms
    // between sway and yaw.
    v.X_u = -0.72253;
    v.X_uu = -1.32742;
    v.X_uuu = -5.86643;
    v.Y_v = -0.88965;
    v.Y_vv = -36.47287;
    v.Y_rv = -0.805;
    v.Y_r = -7.25;
    v.Y_vr = -0.845;
    v.Y_rr = -3.45;
    v.N_v = 0.0313;
    v.N_vv = 3.95645;
    v.N_rv = 0.13;
    v.N_r = -1.9;
    v.N_vr = 0.08;
    v.N_rr = -0.75;
    v.B << 1.0, 0.0, 0.0, 0.0, 0.0, 1.0;
    v.tau_min << -2.0, -1.5;
    v.tau_max << 2.0, 1.5;
    // What the hull can follow (README, "CyberShip II in closed loop"): no
    // sway command (it is not actuated: the upper layer's kinematics hold
    // v = 0), surge forward up to its steady speed at full thrust (0.579
    // m/s), yaw rates of its steady turns at part thrust.
    v.velocity_min << 0.0, 0.0, -0.5;
    v.velocity_max << 0.55, 0.0, 0.5;
    // A std::string, not the literal: assigning a literal here trips gcc 12's
    // -Wrestrict false positive (the build's only warning).
    v.length_unit = std::string("m");
    v.max_prediction_step_s = 0.25;
  } else {
    throw std::invalid_argument("unknown vessel preset '" + preset + "'");
  }
  v.Finalize();
  return v;
}

namespace {

// d/dt (pose, nu) for the full vessel.
Eigen::Matrix<double, 6, 1> FullDerivative(const VesselModel& v,
                                           const Eigen::Matrix<double, 6, 1>& s,
                                           const Eigen::Vector2d& tau,
                                           const Eigen::Vector3d& tau_d,
                                           const Eigen::Vector2d& current_world) {
  const Eigen::Vector3d nu = s.tail<3>();
  Eigen::Matrix<double, 6, 1> ds;
  ds.head<2>() = Rotation2(s(2)) * nu.head<2>() + current_world;
  ds(2) = nu(2);
  ds.tail<3>() = VelocityDerivative<double>(v, nu, tau, tau_d);
  return ds;
}

}  // namespace

VesselState Rk4FullStep(const VesselModel& v,
                        const VesselState& state,
                        const Eigen::Vector2d& tau,
                        const Eigen::Vector3d& tau_d,
                        const Eigen::Vector2d& current_world,
                        double h) {
  Eigen::Matrix<double, 6, 1> s;
  s << state.pose, state.nu;
  const auto k1 = FullDerivative(v, s, tau, tau_d, current_world);
  const auto k2 = FullDerivative(v, s + 0.5 * h * k1, tau, tau_d, current_world);
  const auto k3 = FullDerivative(v, s + 0.5 * h * k2, tau, tau_d, current_world);
  const auto k4 = FullDerivative(v, s + h * k3, tau, tau_d, current_world);
  s += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  VesselState out;
  out.pose = s.head<3>();
  out.nu = s.tail<3>();
  return out;
}

Eigen::Vector2d EquilibriumInput(const VesselModel& v, const Eigen::Vector3d& nu_ref) {
  const Eigen::Vector3d n = CoriolisAndDamping<double>(v, nu_ref);
  // Least squares B tau = n: (B^T B) tau = B^T n; B has full column rank in
  // both presets.
  const Eigen::Matrix2d btb = v.B.transpose() * v.B;
  return btb.ldlt().solve(v.B.transpose() * n);
}

}  // namespace usvdmpc
