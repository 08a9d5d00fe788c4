// The `usvdmpc.run/2` document (SPEC §13) and a short human summary.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "usvdmpc/model/scenario.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc {

// The `reference` backend's counts of a layer record, written only where it
// ran (a layer on Ceres writes neither: its outputs stay as they were).
template <typename Json>
void AddBackendCounts(long long reference_solves, long long fallbacks, Json* out) {
  if (reference_solves == 0) return;
  (*out)["reference_solves"] = reference_solves;
  (*out)["fallbacks"] = fallbacks;
}

// usvdmpc.run/2: the scenario as resolved, the seed and trial index that
// make its random streams, the per-step records, events and metrics.
nlohmann::json RunToJson(const Scenario& scenario,
                         const TrialOptions& options,
                         const TrialResult& result);

// SPEC §11 metrics, the robustness scores (metrics.h) under `scores` and
// the collision measures under `separation`.
nlohmann::json TrialMetricsJson(const TrialMetrics& metrics);

// A few lines for the terminal: convergence, faults, declarations, timing.
std::string RunSummaryText(const Scenario& scenario, const TrialResult& result);

}  // namespace usvdmpc
