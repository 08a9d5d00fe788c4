// The one way into a layer solve with a fault injected (SolveFault in
// layer_types.h): the vessel controller, when a trial's hooks ask for one
// (agent/trial_hooks.h), and the solver tests. The public Solve of either
// layer never injects anything.
#pragma once

#include "usvdmpc/layers/layer_types.h"
#include "usvdmpc/layers/lower_layer.h"
#include "usvdmpc/layers/upper_layer.h"

namespace usvdmpc::internal {

struct SolveInjection {
  static void Solve(UpperLayerSolver* solver,
                    const UpperLayerProblem& problem,
                    UpperLayerSolution* solution,
                    SolveFault fault) {
    solver->SolveInjected(problem, solution, fault);
  }
  static void Solve(LowerLayerSolver* solver,
                    const LowerLayerProblem& problem,
                    LowerLayerSolution* solution,
                    SolveFault fault) {
    solver->SolveInjected(problem, solution, fault);
  }
};

}  // namespace usvdmpc::internal
