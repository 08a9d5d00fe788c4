// The layers' sections of a scenario: horizon, upper, lower and the plant's
// integrator_dt, which the lower layer's period bounds.
#include "io/reader_common.h"

#include <algorithm>
#include <string>

#include "usvdmpc/layers/limits.h"

namespace usvdmpc::internal {

void ScenarioParser::ParseHorizon(const json& v, HorizonConfig* h) const {
  CheckKeys(v, "horizon", {"np", "nc"});
  if (const json* x = Find(v, "np")) h->np = Capped(*x, "horizon.np", 1, kMaxHorizon);
  const int nc_max = std::min(h->np, kMaxControlHorizon);
  if (const json* x = Find(v, "nc")) {
    Capped(*x, "horizon.nc", 1, kMaxControlHorizon);
    h->nc = Integer(*x, "horizon.nc", 1, nc_max);
  } else if (h->nc > nc_max) {
    Fail("horizon.nc", "the default " + std::to_string(h->nc) +
                           " exceeds horizon.np = " + std::to_string(h->np) + "; set horizon.nc");
  }
}

void ScenarioParser::ParseUpper(const json& v, UpperConfig* u) const {
  CheckKeys(v, "upper",
            {"Q", "R", "F", "G", "terminal", "rate", "input_min", "input_max", "kinematics",
             "solver"});
  if (const json* x = Find(v, "Q")) u->Q = Weights<3>(*x, "upper.Q");
  if (const json* x = Find(v, "R")) u->R = Weights<3>(*x, "upper.R");
  if (const json* x = Find(v, "F")) u->F = Weights<3>(*x, "upper.F");
  if (const json* x = Find(v, "G")) u->G = Weights<3>(*x, "upper.G");
  if (const json* x = Find(v, "terminal")) u->terminal = Weights<3>(*x, "upper.terminal");
  if (const json* x = Find(v, "rate")) u->rate = Weights<3>(*x, "upper.rate");
  if (const json* x = Find(v, "input_min")) u->input_min = Vector<3>(*x, "upper.input_min");
  if (const json* x = Find(v, "input_max")) u->input_max = Vector<3>(*x, "upper.input_max");
  CheckBounds(u->input_min, u->input_max, "upper");
  if (const json* x = Find(v, "kinematics")) {
    u->kinematics = Enum(*x, "upper.kinematics", kKinematics);
  }
  if (const json* x = Find(v, "solver")) u->solver = Enum(*x, "upper.solver", kSolvers);
}

void ScenarioParser::ParseLower(const json& v, const HorizonConfig& horizon, LowerConfig* l) const {
  CheckKeys(v, "lower",
            {"Q", "R", "input_min", "input_max", "substeps", "reference", "input_reference", "np",
             "nc", "solver"});
  if (const json* x = Find(v, "Q")) l->Q = Weights<3>(*x, "lower.Q");
  if (const json* x = Find(v, "R")) l->R = Weights<2>(*x, "lower.R");
  if (const json* x = Find(v, "input_min")) l->input_min = Vector<2>(*x, "lower.input_min");
  if (const json* x = Find(v, "input_max")) l->input_max = Vector<2>(*x, "lower.input_max");
  CheckBounds(l->input_min, l->input_max, "lower");
  if (const json* x = Find(v, "substeps")) {
    l->substeps = Capped(*x, "lower.substeps", 1, kMaxLowerSubsteps);
  }
  if (const json* x = Find(v, "reference")) {
    l->reference = Enum(*x, "lower.reference", kLowerReferences);
  }
  if (const json* x = FindSet(v, "input_reference")) {
    l->input_reference = Enum(*x, "lower.input_reference", kInputReferences);
  }
  if (const json* x = Find(v, "solver")) l->solver = Enum(*x, "lower.solver", kSolvers);
  if (const json* x = Find(v, "np"); x && !x->is_null()) {
    l->np = Capped(*x, "lower.np", 1, kMaxHorizon);
  }
  const int np = l->np ? *l->np : horizon.np;
  if (const json* x = Find(v, "nc"); x && !x->is_null()) {
    Capped(*x, "lower.nc", 1, kMaxControlHorizon);
    l->nc = Integer(*x, "lower.nc", 1, std::min(np, kMaxControlHorizon));
  }
}

// lower.nc inherits horizon.nc when absent; that inherited value must still
// fit the lower layer's own prediction horizon.
void ScenarioParser::CheckLowerHorizonDefaults(const Scenario& s) const {
  if (!s.lower.nc && s.lower_nc() > s.lower_np()) {
    Fail("lower.np", "must be at least the control horizon lower.nc inherits from horizon.nc (" +
                         std::to_string(s.horizon.nc) + "), got " + std::to_string(s.lower_np()) +
                         "; set lower.nc as well");
  }
}

void ScenarioParser::ParseIntegratorDt(const json* v, Scenario* s) const {
  const double lower_period = s->dt / s->lower.substeps;
  // Relative slack so that e.g. integrator_dt 0.1 with dt 0.3 and 3
  // substeps (0.09999999999999999) is not refused over rounding.
  const double limit = lower_period * (1.0 + 1e-9);
  if (v && !v->is_null()) {
    const double h = Positive(*v, "integrator_dt");
    if (h > limit) {
      Fail("integrator_dt", "must not exceed the lower-layer period dt / lower.substeps = " +
                                FormatNumber(lower_period) + ", got " + FormatNumber(h));
    }
    // The plant takes round(period / integrator_dt) RK4 steps per period,
    // an int: 1e-10 would overflow it, 1e-7 take minutes per step.
    if (lower_period / h > kMaxIntegratorSubsteps * (1.0 + 1e-9)) {
      Fail("integrator_dt", "must be at least dt / lower.substeps / " +
                                FormatCount(kMaxIntegratorSubsteps) + " = " +
                                FormatNumber(lower_period / kMaxIntegratorSubsteps) +
                                " (the cap of " + FormatCount(kMaxIntegratorSubsteps) +
                                " RK4 steps per lower-layer period), got " + FormatNumber(h));
    }
    s->integrator_dt = h;
  } else if (s->integrator_step() > limit) {
    // The default T/20 would step over a lower-layer period when substeps
    // exceed 20; one RK4 step per period is then the natural default.
    s->integrator_dt = lower_period;
  }
}

}  // namespace usvdmpc::internal
