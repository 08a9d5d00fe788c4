#include "usvdmpc/sim/sensing.h"

#include "usvdmpc/base/rng.h"

namespace usvdmpc {

namespace {

// truth + bias + std (.) n, n three standard normals from `rng`.
Eigen::Vector3d Measured(const Eigen::Vector3d& truth,
                         const std::array<double, 3>& bias,
                         const std::array<double, 3>& std_dev,
                         Rng* rng) {
  Eigen::Vector3d out = truth;
  for (int k = 0; k < 3; ++k) out[k] += bias[k] + std_dev[k] * rng->Normal();
  return out;
}

}  // namespace

Sensing::Sensing(const SensingConfig& config, uint64_t seed, uint64_t trial)
    : config_(config), seed_(seed), trial_(trial) {}

Eigen::Vector3d Sensing::Pose(int i, int t, const Eigen::Vector3d& truth) const {
  if (config_.exact_pose()) return truth;
  Rng rng(seed_, trial_, StreamKind::kSensing, static_cast<uint64_t>(i), static_cast<uint64_t>(t));
  return Measured(truth, config_.pose_bias, config_.pose_std, &rng);
}

Eigen::Vector3d Sensing::Velocity(int i, int t, const Eigen::Vector3d& truth) const {
  if (config_.exact_velocity()) return truth;
  // The same stream as the pose of the step, after its three numbers, so
  // the pose noise does not depend on whether velocities are noisy.
  Rng rng(seed_, trial_, StreamKind::kSensing, static_cast<uint64_t>(i), static_cast<uint64_t>(t));
  for (int k = 0; k < 3; ++k) rng.Normal();
  return Measured(truth, config_.velocity_bias, config_.velocity_std, &rng);
}

Eigen::Vector3d Sensing::LowerVelocity(int i, int t, int q, const Eigen::Vector3d& truth) const {
  if (config_.exact_velocity()) return truth;
  const uint64_t counter = static_cast<uint64_t>(t) << 32 | static_cast<uint64_t>(q);
  Rng rng(seed_, trial_, StreamKind::kLowerSensing, static_cast<uint64_t>(i), counter);
  return Measured(truth, config_.velocity_bias, config_.velocity_std, &rng);
}

}  // namespace usvdmpc
