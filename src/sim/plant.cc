#include "usvdmpc/sim/plant.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "usvdmpc/base/geometry.h"
#include "usvdmpc/model/kinematics.h"
#include "usvdmpc/base/rng.h"

namespace usvdmpc {

namespace {
Eigen::Vector3d ToVector(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }
}  // namespace

Plant::Plant(const Scenario& s, std::vector<const VesselModel*> hulls, uint64_t seed,
             uint64_t trial)
    : s_(s), hulls_(std::move(hulls)), seed_(seed), trial_(trial), vessels_(s.num_vessels()) {
  const Eigen::Vector3d uniform(s.reference.speed, 0.0, 0.0);
  for (int i = 0; i < size(); ++i) {
    Hull& h = vessels_[i];
    h.truth.pose = ToVector(s.initial_poses[i]);
    h.truth.nu = s.initial_velocities.empty() ? uniform : ToVector(s.initial_velocities[i]);
    h.model_velocity = h.truth.nu;
    if (s.disturbance.gust.std > 0.0) {
      Rng rng(seed_, trial_, StreamKind::kGust, i, 0);
      h.gust = s.disturbance.gust.std * Eigen::Vector2d(rng.Normal(), rng.Normal());
    }
  }
}

const Eigen::Vector3d& Plant::lower_velocity(int i) const {
  return s_.plant == PlantMode::kDynamic ? vessels_[i].truth.nu : vessels_[i].model_velocity;
}

Eigen::Vector2d Plant::current(int i) const {
  return s_.disturbance.current.speed * UnitVector(s_.disturbance.current.direction) +
         vessels_[i].gust;
}

double Plant::ActuatorScale(int i, int t) const {
  double scale = 1.0;
  for (const FaultConfig& f : s_.faults) {
    if (f.type == FaultType::kActuator && f.agent == i + 1 && t >= f.start && t < f.end) {
      scale *= 1.0 - f.magnitude;
    }
  }
  return scale;
}

void Plant::ApplyThrust(int i, const Eigen::Vector2d& tau, double h) {
  Hull& hull = vessels_[i];
  const int sub = std::max(1, static_cast<int>(std::lround(h / s_.integrator_step())));
  const double h_int = h / sub;
  if (s_.plant == PlantMode::kDynamic) {
    const Eigen::Vector3d tau_force(s_.disturbance.force.surge, s_.disturbance.force.sway,
                                    s_.disturbance.force.yaw);
    const Eigen::Vector2d water = current(i);
    for (int m = 0; m < sub; ++m) {
      hull.truth = Rk4FullStep(*hulls_[i], hull.truth, tau, tau_force, water, h_int);
    }
  } else {
    for (int m = 0; m < sub; ++m) {
      hull.model_velocity =
          Rk4VelocityStep<double>(*hulls_[i], hull.model_velocity, tau, Eigen::Vector3d::Zero(),
                                  h_int);
    }
  }
}

void Plant::ApplyCommand(int i, const Eigen::Vector3d& command) {
  VesselState& z = vessels_[i].truth;
  z.pose = KinematicStep(z.pose, command, z.pose.z(), s_.dt, s_.dt * current(i));
  z.nu = command;
}

void Plant::AdvanceGusts(int t) {
  const GustConfig& g = s_.disturbance.gust;
  if (g.std <= 0.0) return;
  const double a = std::exp(-s_.dt / g.tau);
  const double b = g.std * std::sqrt(1.0 - a * a);
  for (int i = 0; i < size(); ++i) {
    Rng rng(seed_, trial_, StreamKind::kGust, i, t + 1);
    vessels_[i].gust = a * vessels_[i].gust + b * Eigen::Vector2d(rng.Normal(), rng.Normal());
  }
}

}  // namespace usvdmpc
