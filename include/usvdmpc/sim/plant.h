// The fleet's physical truth (SPEC §4, §5): every hull's pose and body
// velocity, the water's current and gusts, and the actuator faults that act
// on the hulls. Nothing here is known to the controllers except through what
// they measure.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "usvdmpc/model/scenario.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {

class Plant {
 public:
  // Initial poses and velocities from the scenario (SPEC §15 `initial`);
  // gusts from the trial's stream (seed, trial, gust, vessel, step). Hull i
  // moves by *hulls[i] (one model per vessel: mixed fleets); the models must
  // outlive the plant.
  Plant(const Scenario& scenario, std::vector<const VesselModel*> hulls, uint64_t seed,
        uint64_t trial);

  int size() const { return static_cast<int>(vessels_.size()); }
  const VesselState& state(int i) const { return vessels_[i].truth; }

  // The body velocity the lower layer acts on: the hull's own in the dynamic
  // plant; in the kinematic plant the velocity state of the vessel's
  // dynamics driven by the applied inputs, which moves nothing (SPEC §4) but
  // is what paper Fig. 8 plots.
  const Eigen::Vector3d& lower_velocity(int i) const;

  // Current plus gust at vessel i (world frame, L/s), held over a period.
  Eigen::Vector2d current(int i) const;

  // The factor 1 - magnitude of every actuator fault active on vessel i at
  // step t (SPEC §6.3).
  double ActuatorScale(int i, int t) const;

  // Holds the applied input tau over one lower-layer period h, in RK4 steps
  // of about integrator_dt: the hull in the dynamic plant, the velocity
  // state alone in the kinematic plant.
  void ApplyThrust(int i, const Eigen::Vector2d& tau, double h);

  // Kinematic plant: the ideal inner loop moves vessel i by the upper
  // layer's prediction map with the applied command over one period T.
  void ApplyCommand(int i, const Eigen::Vector3d& command);

  // The gusts of step t + 1 (exact discretisation of the Gauss-Markov
  // process over T).
  void AdvanceGusts(int t);

 private:
  struct Hull {
    VesselState truth;
    Eigen::Vector3d model_velocity = Eigen::Vector3d::Zero();  // kinematic plant
    Eigen::Vector2d gust = Eigen::Vector2d::Zero();
  };
  const Scenario& s_;
  std::vector<const VesselModel*> hulls_;
  uint64_t seed_, trial_;
  std::vector<Hull> vessels_;
};

}  // namespace usvdmpc
