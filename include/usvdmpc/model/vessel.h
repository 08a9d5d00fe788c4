// Vessel models (SPEC §4): 3-DOF kinematics and Fossen-form dynamics.
//
//   z_dot  = R(psi) nu + (c_x, c_y, 0)                      kinematics
//   M nu_dot + C(nu) nu + D(nu) nu = B tau + tau_d          dynamics
//
// The dynamics are templated on the scalar so that Ceres can differentiate
// them (the lower-layer MPC predicts with exactly this code).
#pragma once

#include <cmath>
#include <string>

#include <Eigen/Core>
#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "usvdmpc/model/scenario.h"

namespace usvdmpc {

// Constant parameters of one vessel. Hydrodynamic coefficients use the SNAME
// notation of the CyberShip II papers with the bars dropped: X_u is linear
// surge damping, X_uuu the u^3 term, and a two-letter subscript ab stands for
// |a|b, the force along the second velocity scaled by the size of the first:
// X_uu = X_|u|u, Y_vv = Y_|v|v, Y_rv = Y_|r|v, Y_vr = Y_|v|r, N_vv = N_|v|v,
// and so on. They enter D(nu) as in SPEC §4:
//   d11 = -X_u - X_uu |u| - X_uuu u^2
//   d22 = -Y_v - Y_vv |v| - Y_rv |r|,   d23 = -Y_r - Y_vr |v| - Y_rr |r|
//   d32 = -N_v - N_vv |v| - N_rv |r|,   d33 = -N_r - N_vr |v| - N_rr |r|
// The paper preset leaves all damping and added mass at zero.
struct VesselModel {
  std::string name;
  double m = 0.0;    // mass
  double I_z = 0.0;  // yaw moment of inertia
  double x_g = 0.0;  // longitudinal centre of gravity
  // Added mass.
  double X_udot = 0.0, Y_vdot = 0.0, Y_rdot = 0.0, N_vdot = 0.0, N_rdot = 0.0;
  // Damping: surge; sway force from sway (d22) and from yaw rate (d23); yaw
  // moment from sway (d32) and from yaw rate (d33).
  double X_u = 0.0, X_uu = 0.0, X_uuu = 0.0;
  double Y_v = 0.0, Y_vv = 0.0, Y_rv = 0.0;
  double Y_r = 0.0, Y_vr = 0.0, Y_rr = 0.0;
  double N_v = 0.0, N_vv = 0.0, N_rv = 0.0;
  double N_r = 0.0, N_vr = 0.0, N_rr = 0.0;
  // Input matrix B (3x2), tau = (thrust, rudder/yaw input).
  Eigen::Matrix<double, 3, 2> B = Eigen::Matrix<double, 3, 2>::Zero();
  // Hard input bounds of the actuators: the lower layer's bounds unless the
  // scenario sets lower.input_min/max.
  Eigen::Vector2d tau_min = Eigen::Vector2d::Constant(-1.0);
  Eigen::Vector2d tau_max = Eigen::Vector2d::Constant(1.0);
  // The velocity envelope (u, v, r) the upper layer may command: its bounds
  // unless the scenario sets upper.input_min/max. A component with min == max
  // is held there (an underactuated hull's sway).
  Eigen::Vector3d velocity_min = Eigen::Vector3d::Constant(-2.0);
  Eigen::Vector3d velocity_max = Eigen::Vector3d::Constant(2.0);
  // The unit of every length in the model and in outputs: "L" (abstract,
  // SPEC D2) or "m".
  std::string length_unit = "L";
  // The lower layer's tau_eq reading unless the scenario sets one (SPEC §10,
  // scenario lower.input_reference).
  InputReference input_reference = InputReference::kSteadyState;
  // Longest RK4 step the lower-layer prediction may take (0: one step per
  // lower period). Strong nonlinear damping makes a 2 s RK4 step unstable.
  double max_prediction_step_s = 0.0;

  // Derived (filled by Finalize()): M = M_RB + M_A and its inverse, and the
  // steady surge speed at full thrust on a straight line (infinite without
  // surge damping).
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d M_inv = Eigen::Matrix3d::Zero();
  double max_steady_speed = 0.0;

  void Finalize();
};

// Relative errors of a controller's model (SPEC §15 `controller`): mass and
// added mass scaled by 1 + mass, inertia by 1 + inertia, every damping
// coefficient by 1 + damping.
struct ModelPerturbation {
  double mass = 0.0;
  double inertia = 0.0;
  double damping = 0.0;
};
VesselModel PerturbedModel(const VesselModel& model, const ModelPerturbation& error);

// Whether two models have the same dynamics and bounds (a workspace's
// solvers may be reused between them).
bool SameDynamics(const VesselModel& a, const VesselModel& b);

// The presets of SPEC §4. Throws std::invalid_argument for an unknown name.
VesselModel MakeVesselModel(const std::string& preset);
bool IsKnownVesselPreset(const std::string& preset);

// n(nu) = C(nu) nu + D(nu) nu, the Coriolis/centripetal and damping forces.
template <typename T>
Eigen::Matrix<T, 3, 1> CoriolisAndDamping(const VesselModel& v,
                                          const Eigen::Matrix<T, 3, 1>& nu) {
  using std::abs;
  const T u = nu(0), sway = nu(1), r = nu(2);
  // Rigid body + added mass Coriolis (Fossen 2011, eqs. 6.43/6.51), with the
  // usual symmetry Y_rdot = N_vdot assumed in C_A.
  const T c13 = v.m * (v.x_g * r + sway) - (v.Y_vdot * sway + v.Y_rdot * r);
  const T c23 = (v.m - v.X_udot) * u;
  // Damping, linear plus nonlinear terms (the comment on VesselModel).
  const T abs_v = abs(sway), abs_r = abs(r);
  const T d11 = -v.X_u - v.X_uu * abs(u) - v.X_uuu * u * u;
  const T d22 = -v.Y_v - v.Y_vv * abs_v - v.Y_rv * abs_r;
  const T d23 = -v.Y_r - v.Y_vr * abs_v - v.Y_rr * abs_r;
  const T d32 = -v.N_v - v.N_vv * abs_v - v.N_rv * abs_r;
  const T d33 = -v.N_r - v.N_vr * abs_v - v.N_rr * abs_r;
  Eigen::Matrix<T, 3, 1> n;
  n(0) = -c13 * r + d11 * u;
  n(1) = c23 * r + d22 * sway + d23 * r;
  n(2) = c13 * u - c23 * sway + d32 * sway + d33 * r;
  return n;
}

// nu_dot = M^-1 (B tau + tau_d - n(nu)).
template <typename T>
Eigen::Matrix<T, 3, 1> VelocityDerivative(const VesselModel& v,
                                          const Eigen::Matrix<T, 3, 1>& nu,
                                          const Eigen::Matrix<T, 2, 1>& tau,
                                          const Eigen::Vector3d& tau_d) {
  // Written out with double coefficients: casting M^-1 and B to T would turn
  // each product into a Jet-by-Jet product in the autodiff solves.
  const Eigen::Matrix<T, 3, 1> n = CoriolisAndDamping(v, nu);
  Eigen::Matrix<T, 3, 1> force;
  for (int i = 0; i < 3; ++i) {
    force(i) = v.B(i, 0) * tau(0) + v.B(i, 1) * tau(1) + (tau_d(i) - n(i));
  }
  Eigen::Matrix<T, 3, 1> out;
  for (int i = 0; i < 3; ++i) {
    out(i) = v.M_inv(i, 0) * force(0) + v.M_inv(i, 1) * force(1) + v.M_inv(i, 2) * force(2);
  }
  return out;
}

// One classic RK4 step of the velocity dynamics with tau held constant.
template <typename T>
Eigen::Matrix<T, 3, 1> Rk4VelocityStep(const VesselModel& v,
                                       const Eigen::Matrix<T, 3, 1>& nu,
                                       const Eigen::Matrix<T, 2, 1>& tau,
                                       const Eigen::Vector3d& tau_d,
                                       double h) {
  const Eigen::Matrix<T, 3, 1> k1 = VelocityDerivative(v, nu, tau, tau_d);
  const Eigen::Matrix<T, 3, 1> k2 = VelocityDerivative<T>(v, nu + (0.5 * h) * k1, tau, tau_d);
  const Eigen::Matrix<T, 3, 1> k3 = VelocityDerivative<T>(v, nu + (0.5 * h) * k2, tau, tau_d);
  const Eigen::Matrix<T, 3, 1> k4 = VelocityDerivative<T>(v, nu + h * k3, tau, tau_d);
  return nu + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

// State of the full 6-dimensional vessel: pose z = (x, y, psi), velocity nu.
struct VesselState {
  Eigen::Vector3d pose = Eigen::Vector3d::Zero();
  Eigen::Vector3d nu = Eigen::Vector3d::Zero();
};

// One RK4 step of pose and velocity together, with a world-frame current
// (c_x, c_y) and a body-frame disturbance force tau_d held constant.
VesselState Rk4FullStep(const VesselModel& v,
                        const VesselState& s,
                        const Eigen::Vector2d& tau,
                        const Eigen::Vector3d& tau_d,
                        const Eigen::Vector2d& current_world,
                        double h);

// The input that holds nu_ref in steady state: the least-squares solution of
// B tau = n(nu_ref).
Eigen::Vector2d EquilibriumInput(const VesselModel& v, const Eigen::Vector3d& nu_ref);

}  // namespace usvdmpc
