// The model's size limits, owned here: the scenario reader checks a file
// against them (formation, topology and vessel ids), and whatever sizes
// itself by the fleet can rely on them.
#pragma once

namespace usvdmpc {

// Vessels in a fleet (formation.offsets, formation.n, vessel ids).
inline constexpr int kMaxVessels = 64;

}  // namespace usvdmpc
