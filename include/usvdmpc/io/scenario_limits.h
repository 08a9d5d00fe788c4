// Limits of a scenario file: ranges a user means, so that a mistyped file is
// bad input, named with its cap, rather than hours of work or gigabytes of
// output; 50 vessels with N_p 20 and N_c 19 are well inside them. The caps of
// the scenario reader are here; the others live with their owners:
//   kMaxVessels                       model/limits.h (included here)
//   kMaxHorizon, kMaxControlHorizon   layers/limits.h (N_p, N_c; included here)
//   kMaxJsonDepth                     base/json.h (any JSON document)
//   WindowConfig::kMaxLength          model/scenario.h (pv.window.length;
//                                     kMaxDetectorWindow here names it)
#pragma once

#include "usvdmpc/layers/limits.h"
#include "usvdmpc/model/limits.h"
#include "usvdmpc/model/scenario.h"

namespace usvdmpc {

inline constexpr int kMaxSteps = 10'000;
inline constexpr int kMaxLowerSubsteps = 100;
inline constexpr int kMaxFaults = 1'000;
inline constexpr int kMaxPathPieces = 1'000;
// The detector's own cap, which the reader checks through
// USVDMPC_DETECTOR_PARAMETERS; kept under this name for the code that used it.
inline constexpr int kMaxDetectorWindow = WindowConfig::kMaxLength;
inline constexpr int kMaxLatency = 1'000;  // network.latency, in steps
// RK4 steps of the plant per lower-layer period (integrator_dt >=
// dt / lower.substeps / this) and per trial, over every vessel.
inline constexpr double kMaxIntegratorSubsteps = 100'000;
inline constexpr double kMaxTrialIntegratorSteps = 1e9;
// The layer solves' work per trial, in units of one residual's derivative
// with respect to one input of a solve (about a microsecond each on one
// core, or less): steps x vessels x (N_p N_c^2 + lower.substeps x m x
// N_p,lower N_c,lower^2), m the lower layer's RK4 steps per prediction step.
// 1e10 is a trial of a few hours.
inline constexpr double kMaxTrialWork = 1e10;

}  // namespace usvdmpc
