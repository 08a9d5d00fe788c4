// What each vessel measures of its own state (SPEC §15 `sensing`): the
// plant's truth plus a constant bias plus zero-mean Gaussian noise per
// component,
//   pose_meas(i, t) = pose(i, t) + b_pose + diag(s_pose) n,   n ~ N(0, I3),
//   nu_meas(i, t)   = nu(i, t)   + b_nu   + diag(s_nu) n',
// with n, n' drawn from the trial's counter-based streams (seed, trial,
// sensing, vessel, step) and, for the lower layer's period q of step t,
// (seed, trial, lower sensing, vessel, t << 32 | q), so cells stay paired.
// The controllers see only the measurement (compensation, both layers, the
// pose they send); the metrics use the truth. With every std and bias 0 the
// measurement is the truth itself, bit for bit.
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "usvdmpc/model/scenario.h"

namespace usvdmpc {

class Sensing {
 public:
  Sensing(const SensingConfig& config, uint64_t seed, uint64_t trial);

  // The pose [x, y, psi] vessel i (0-based) measures at the start of step t.
  Eigen::Vector3d Pose(int i, int t, const Eigen::Vector3d& truth) const;
  // The body velocity [u, v, r] the upper layer of vessel i measures at t.
  Eigen::Vector3d Velocity(int i, int t, const Eigen::Vector3d& truth) const;
  // The body velocity the lower layer measures in its period q of step t.
  Eigen::Vector3d LowerVelocity(int i, int t, int q, const Eigen::Vector3d& truth) const;

 private:
  const SensingConfig& config_;
  uint64_t seed_, trial_;
};

}  // namespace usvdmpc
