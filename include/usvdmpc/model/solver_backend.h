// Which solver a layer runs. A scenario value (scenario.h `upper.solver`,
// `lower.solver`), so it lives in model/; the layers' other value types are
// in layers/layer_types.h.
#pragma once

namespace usvdmpc {

// Ceres (the default), or the problem-specific dense solver of
// reference_solver.h with Ceres as its fallback: a reference solve that does
// not converge is solved again by Ceres from the same warm start, and the
// solution says so (`fallback`).
enum class SolverBackend { kCeres, kReference };

const char* ToString(SolverBackend b);

}  // namespace usvdmpc
