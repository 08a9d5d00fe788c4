// What a Scenario must satisfy for a trial to run (IsRunnable, simulation.h).
// The scenario reader refuses all of it first, with the file and path
// (io/scenario_io.h, which also caps sizes a user means); these are the rules
// without which FleetSimulation would index past a vector or divide by zero
// when a program builds its Scenario in code. The layers' own options are
// checked by their solvers' constructors (layer_types.h).
#include <cmath>
#include <sstream>
#include <string>

#include "base/field_check.h"
#include "usvdmpc/layers/limits.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc {

namespace {

class ScenarioCheck : public internal::FieldCheck {
 public:
  explicit ScenarioCheck(std::string* error) : internal::FieldCheck("Scenario", error) {}

  // A 1-based vessel id of a fleet of n.
  void Id(const std::string& field, int id, int n) {
    Require(id >= 1 && id <= n, field, id, "must be a vessel id in 1.." + std::to_string(n));
  }
};

std::string Indexed(const std::string& field, size_t i) {
  return field + "[" + std::to_string(i) + "]";
}

}  // namespace

bool IsRunnable(const Scenario& s, std::string* error) {
  ScenarioCheck check(error);
  const int n = s.num_vessels();
  check.Require(s.steps >= 1, "steps", s.steps, "must be >= 1");
  check.Positive("dt", s.dt);
  check.Require(n >= 1, "offsets.size()", n, "must be >= 1 (one offset per vessel)");
  check.Require(static_cast<int>(s.initial_poses.size()) == n, "initial_poses.size()",
                s.initial_poses.size(), "must be the number of vessels, " + std::to_string(n));
  check.Require(s.initial_velocities.empty() || static_cast<int>(s.initial_velocities.size()) == n,
                "initial_velocities.size()", s.initial_velocities.size(),
                "must be 0 (uniform) or the number of vessels, " + std::to_string(n));
  check.Require(s.horizon.np >= 1 && s.horizon.np <= kMaxHorizon, "horizon.np", s.horizon.np,
                "must be in 1.." + std::to_string(kMaxHorizon) + " (kMaxHorizon)");
  check.Require(s.horizon.nc >= 1 && s.horizon.nc <= kMaxControlHorizon &&
                    s.horizon.nc <= s.horizon.np,
                "horizon.nc", s.horizon.nc,
                "must be in 1.." + std::to_string(kMaxControlHorizon) +
                    " (kMaxControlHorizon) and <= horizon.np");
  check.Require(s.lower.substeps >= 1, "lower.substeps", s.lower.substeps, "must be >= 1");
  check.Positive("integrator_step()", s.integrator_step());
  check.Require(s.pv.drop_timeout >= 1, "pv.drop_timeout", s.pv.drop_timeout, "must be >= 1");
  check.Require(s.pv.window.length >= 1, "pv.window.length", s.pv.window.length, "must be >= 1");
  for (size_t k = 0; k < s.faults.size(); ++k) {
    const FaultConfig& f = s.faults[k];
    const std::string field = Indexed("faults", k);
    if (IsLinkFault(f.type)) {
      check.Id(field + ".link[0]", f.link[0], n);
      check.Id(field + ".link[1]", f.link[1], n);
    } else {
      check.Id(field + ".agent", f.agent, n);
    }
  }
  for (size_t k = 0; k < s.network.links.size(); ++k) {
    const LinkNetworkConfig& l = s.network.links[k];
    check.Id(Indexed("network.links", k) + ".link[0]", l.link[0], n);
    check.Id(Indexed("network.links", k) + ".link[1]", l.link[1], n);
  }
  for (size_t k = 0; k < s.vessel_classes.size(); ++k) {
    for (size_t j = 0; j < s.vessel_classes[k].ids.size(); ++j) {
      check.Id(Indexed(Indexed("vessel_classes", k) + ".ids", j), s.vessel_classes[k].ids[j], n);
    }
  }
  return check.ok();
}

}  // namespace usvdmpc
