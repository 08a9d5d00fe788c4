// The upper layer's Ceres residuals as the solver lays them out (merged per
// state, src/upper_layer.cc), exposed inside the project so that the tests
// can hold the analytic Jacobian to autodiff of the same functor.
#pragma once

#include <vector>

#include "usvdmpc/layers/upper_layer.h"

namespace usvdmpc::internal {

enum class UpperJacobian { kAnalytic, kAutodiff };

// The residuals at u (3 N_c values) and their Jacobian, row-major
// (residuals x 3 N_c). False when the residuals are not finite.
bool EvaluateUpperResiduals(const UpperLayerOptions& options,
                            const UpperLayerProblem& problem,
                            const std::vector<double>& u,
                            UpperJacobian method,
                            std::vector<double>* residuals,
                            std::vector<double>* jacobian);

}  // namespace usvdmpc::internal

namespace usvdmpc {

// Number of term-by-term residuals of problem F_i for a given structure
// (the layout of UpperReferenceResiduals, reference_solver.h).
int UpperResidualCount(int np, int nc, bool use_assumed, int num_neighbours, bool rate_term);

}  // namespace usvdmpc
