// The kinematic prediction map (SPEC §4, §7, §7.3): one forward-Euler period T
// of z_dot = R(psi_r) u, plus a per-period displacement D,
//
//   z(k+1) = z(k) + T R(psi_r) u + (D, 0),     z = (x, y, psi), u = (u, v, r),
//
// with psi_r the heading that rotates the body velocity: z(k)'s own
// (nonlinear kinematics) or the heading at the start of the prediction
// (frozen heading, the paper's LTV form).  D is the drift the caller knows
// about: the disturbance estimate d_hat of post-verification in the upper
// layer's prediction and the assumed trajectory, T·c (current plus gust) in
// the kinematic plant.
//
// This is the only place the map is written. The upper layer's Ceres
// residuals (on Jets), its rollout, the assumed trajectory, the kinematic
// plant and the reference solver all call it, so the plant moves by exactly
// the map the controller predicts with.
#pragma once

#include <cmath>

#include <Eigen/Core>

namespace usvdmpc {

// One period on separate coordinates. T is the state's scalar (double or a
// Ceres Jet), A that of cos/sin of psi_r (T, or double when psi_r is fixed).
template <typename T, typename A>
inline void KinematicStep(const A& cos_r,
                          const A& sin_r,
                          const T& u,
                          const T& v,
                          const T& r,
                          double dt_s,
                          const Eigen::Vector2d& displacement,
                          T* x,
                          T* y,
                          T* psi) {
  *x += dt_s * (cos_r * u - sin_r * v) + displacement.x();
  *y += dt_s * (sin_r * u + cos_r * v) + displacement.y();
  *psi += dt_s * r;
}

// The same on pose vectors, rotating by `rotation_heading`.
inline Eigen::Vector3d KinematicStep(const Eigen::Vector3d& z,
                                     const Eigen::Vector3d& u,
                                     double rotation_heading,
                                     double dt_s,
                                     const Eigen::Vector2d& displacement) {
  Eigen::Vector3d next = z;
  KinematicStep(std::cos(rotation_heading), std::sin(rotation_heading), u.x(), u.y(), u.z(), dt_s,
                displacement, &next.x(), &next.y(), &next.z());
  return next;
}

}  // namespace usvdmpc
