// Metrics of one trial (SPEC §11) and summary statistics of samples.
#pragma once

#include <array>
#include <optional>
#include <vector>

#include "usvdmpc/scenario.h"

namespace usvdmpc {

struct FaultMetrics {
  bool in_run = true;  // false: the fault starts at or after the last step run
  bool detected = false;
  std::optional<int> detection_delay;  // steps after start; null if not detected
  std::optional<int> recovery_steps;   // null if never back in band
  double peak_formation_error = 0.0;   // within [start, end + recover_within)
};

struct TrialMetrics {
  std::optional<int> converged_step;
  double final_formation_error = 0.0;
  std::optional<double> peak_formation_error;  // from the converged step on
  double rms_formation_error = 0.0;             // over [settle_within, steps)
  int false_alarms = 0;
  bool diverged = false;
  bool success = false;
  bool post_verification = false;  // detection figures are meaningful
  std::vector<FaultMetrics> faults;
};

// A declaration of the link sender -> receiver (1-based) at a step.
struct Declaration {
  int step = 0;
  int sender = 0;
  int receiver = 0;
};

// The links (1-based [sender, receiver]) each fault corrupts (SPEC §6.3).
std::vector<std::vector<std::array<int, 2>>> CorruptedLinks(const Scenario& scenario);

// SPEC §11 from the formation error series and the declarations.
TrialMetrics ComputeTrialMetrics(const Scenario& scenario,
                                 const std::vector<double>& formation_error,
                                 const std::vector<Declaration>& declarations,
                                 bool diverged);

// First step t at or after `from` where E stays <= tolerance for `hold`
// consecutive steps (or to the end of the series); nullopt if none.
std::optional<int> FirstInBand(const std::vector<double>& formation_error,
                               int from,
                               double tolerance,
                               int hold);

// Percentile by linear interpolation between order statistics (the
// "type 7" definition of Hyndman & Fan, numpy's default); q in [0, 1].
// Sorts a copy; empty input gives NaN.
double Percentile(std::vector<double> samples, double q);

struct SampleSummary {
  long long count = 0;
  double mean = 0.0, p50 = 0.0, p95 = 0.0, p99 = 0.0, max = 0.0;
};
SampleSummary Summarize(const std::vector<double>& samples);

}  // namespace usvdmpc
