// The lower layer's Ceres residuals as the solver lays them out
// (src/lower_layer.cc), exposed inside the project so that the tests can hold
// the analytic Jacobian to autodiff of the same functor.
#pragma once

#include <vector>

#include "usvdmpc/layers/lower_layer.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc::internal {

enum class LowerJacobian { kAnalytic, kAutodiff };

// The residuals at tau (2 N_c values) and their Jacobian, row-major
// (residuals x 2 N_c), for problem.tau_d's disturbance. False when the
// residuals are not finite. `model` must be finalized.
bool EvaluateLowerResiduals(const VesselModel& model,
                            const LowerLayerOptions& options,
                            const LowerLayerProblem& problem,
                            const std::vector<double>& tau,
                            LowerJacobian method,
                            std::vector<double>* residuals,
                            std::vector<double>* jacobian);

}  // namespace usvdmpc::internal
