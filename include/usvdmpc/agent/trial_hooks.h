// What a caller may watch and change of a running trial, in one interface:
// observers of each layer problem (the benchmarks record their instances
// with them, tests/support/bench_instances.cc) and faults injected into a
// layer solve (tests). TrialOptions::hooks (sim/simulation.h) holds one; the
// vessel controller calls it around each solve (vessel_controller.h). Null,
// the default, costs one branch per solve; the defaults below watch nothing
// and inject nothing, so an override names only what it uses.
//
// It lives in agent/ because the controller, which builds the problems and
// runs the solves, calls it (Layer comes from events.h).
#pragma once

#include "usvdmpc/agent/events.h"
#include "usvdmpc/layers/layer_types.h"

namespace usvdmpc {

class TrialHooks {
 public:
  virtual ~TrialHooks() = default;

  // Problem F_i of `vessel` (0-based) at `step`, just before it is solved.
  virtual void OnUpperProblem(int /*vessel*/, int /*step*/, const UpperLayerProblem& /*problem*/) {}
  // Problem P_i of `vessel` at `step`, just before it is solved (once per
  // lower period of the step).
  virtual void OnLowerProblem(int /*vessel*/, int /*step*/, const LowerLayerProblem& /*problem*/) {}
  // The fault to inject into the solve of `layer` by `vessel` at `step`
  // (SolveFault, layer_types.h). A failure makes the solver fall back on its
  // warm start; the trial counts it, logs a solver_failure event and carries
  // on.
  virtual SolveFault OnSolve(Layer /*layer*/, int /*vessel*/, int /*step*/) {
    return SolveFault::kNone;
  }
};

}  // namespace usvdmpc
