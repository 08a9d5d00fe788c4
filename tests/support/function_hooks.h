// TrialHooks (agent/trial_hooks.h) made of functions, for the tests and
// benchmarks that need one or two of them; an empty function watches or
// injects nothing.
#pragma once

#include <functional>

#include "usvdmpc/agent/trial_hooks.h"

namespace usvdmpc {

struct FunctionHooks final : TrialHooks {
  std::function<void(int vessel, int step, const UpperLayerProblem&)> upper;
  std::function<void(int vessel, int step, const LowerLayerProblem&)> lower;
  std::function<SolveFault(Layer, int vessel, int step)> fault;

  void OnUpperProblem(int vessel, int step, const UpperLayerProblem& problem) override {
    if (upper) upper(vessel, step, problem);
  }
  void OnLowerProblem(int vessel, int step, const LowerLayerProblem& problem) override {
    if (lower) lower(vessel, step, problem);
  }
  SolveFault OnSolve(Layer layer, int vessel, int step) override {
    return fault ? fault(layer, vessel, step) : SolveFault::kNone;
  }
};

}  // namespace usvdmpc
