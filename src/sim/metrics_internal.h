// Steps of the trial metrics (ComputeTrialMetrics, usvdmpc/sim/metrics.h)
// that the metrics' tests check on their own. Internal to the library.
#pragma once

#include <optional>
#include <vector>

#include "usvdmpc/sim/metrics.h"

namespace usvdmpc {

// From the per-step closest pairs (t < steps run).
SeparationMetrics ComputeSeparation(const std::vector<PairSeparation>& per_step,
                                    double safety_distance);

// First step t at or after `from` that is in band: E <= tolerance at every
// step of [t, t + hold) (cut at the end of the series); nullopt if none.
std::optional<int> FirstInBand(const std::vector<double>& formation_error,
                               int from,
                               double tolerance,
                               int hold);

}  // namespace usvdmpc
