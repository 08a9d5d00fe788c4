// The layers' size limits, one constant each, owned here: the scenario
// reader checks a file against them and the layers' constructors check
// their options against them.
#pragma once

namespace usvdmpc {

// Prediction horizon N_p of either layer (horizon.np, lower.np).
inline constexpr int kMaxHorizon = 30;
// Control horizon N_c of either layer (horizon.nc, lower.nc): the largest
// with a compile-time sized Ceres cost function (DispatchControlHorizon).
inline constexpr int kMaxControlHorizon = 20;

}  // namespace usvdmpc
