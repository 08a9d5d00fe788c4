// Metrics of one trial (SPEC §11) and summary statistics of samples.
//
// Every rule below is a definition users cite; tests/metrics_test.cc checks
// each on hand-made series. Step arithmetic is done in 64 bits and every
// window is cut at the last step run, so no accepted value (ends and
// windows up to INT_MAX) can overflow.
#pragma once

#include <array>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "usvdmpc/agent/events.h"
#include "usvdmpc/model/scenario.h"
#include "usvdmpc/net/network.h"

namespace usvdmpc {

// A run of steps after convergence with E > tolerance (SPEC §11): from its
// first step until the formation is in band again (E <= tolerance for `hold`
// steps, or to the last step).
struct Excursion {
  int start = 0;
  std::optional<int> length;  // steps out until in band again; null: still open at the end
  double peak_formation_error = 0.0;
};

struct FaultMetrics {
  bool in_run = true;  // false: the fault starts at or after the last step run
  // A declaration on a link the fault corrupts at a step of its active window
  // A = [start, end); the delay is that step - start (0: the first corrupted
  // message).
  bool detected = false;
  std::optional<int> detection_delay;
  // No declaration in A but one in [end, end + recover_within): the
  // corruption was seen only when it stopped. Never a detection.
  bool detected_late = false;
  std::optional<int> late_after_end;  // that step - end (0: the first genuine message)
  // Within the assessment window W = [start, end + recover_within), cut at
  // the last step: the first step with E > tolerance (null: E never left the
  // band), the steps from start to the first step after onset from which E
  // stays in band to the end of W (0 without onset; null when E is out of
  // band at W's last step), the steps of W out of band, the peak of E.
  std::optional<int> onset;
  std::optional<int> recovery_steps;
  int out_of_band_steps = 0;
  double peak_formation_error = 0.0;
};

// Continuous robustness scores of one trial, from the quantities above, so
// that an optimiser (usvdmpc search, search.h) has a slope to follow where the
// pass/fail metrics are flat. Formation errors are capped at
// `success.diverged` (a non-finite E counts as that cap), so every score of a
// completed trial is finite. Per fault, with A = [start, end) and W = [start,
// end + recover_within) cut at the last step as for FaultMetrics:
//
//   margin          = tolerance - max_{t in W} E(t)
//                     (negative: the fault broke the formation);
//   stealth_margin  = tolerance - max_{t in [start, d]} E(t), d the step of
//                     the first declaration in A on a link the fault
//                     corrupts (a §11 detection), or W's last step when it
//                     is not detected; E(d) is still the damage of messages
//                     accepted before the declaration (negative: damage
//                     beyond tolerance before anyone noticed);
//   detection_delay = d - start when detected in A, else |W| (censored: an
//                     undetected or late-detected fault counts as unseen for
//                     the whole window, as §11 never counts a late detection);
//                     |W| for algorithms without post-verification (steps).
//
// Over several faults a score is the worst of them (the smallest margin, the
// longest delay); faults that start after the last step run are skipped.
// With no fault in the run the margins are the fault-free margin, tolerance -
// max E over [settle_within, steps) (the last step alone when the run is
// shorter), and detection_delay is 0. Larger margins are safer; a worst-case
// search minimises them (or maximises the delay).
struct RobustnessScores {
  double margin = std::numeric_limits<double>::quiet_NaN();
  double stealth_margin = std::numeric_limits<double>::quiet_NaN();
  double detection_delay = std::numeric_limits<double>::quiet_NaN();
};

// The scores by name, for search objectives and outputs.
enum class ScoreKind { kMargin, kStealthMargin, kDetectionDelay };
inline constexpr ScoreKind kAllScores[] = {ScoreKind::kMargin, ScoreKind::kStealthMargin,
                                           ScoreKind::kDetectionDelay};
const char* ToString(ScoreKind score);
// nullopt for an unknown name.
std::optional<ScoreKind> ScoreKindFromString(const std::string& name);
double ScoreOf(const RobustnessScores& scores, ScoreKind score);

// The closest pair of vessels at one step.
struct PairSeparation {
  double distance = std::numeric_limits<double>::infinity();  // infinite with < 2 vessels
  int first = 0, second = 0;  // 1-based ids, first < second; 0 with < 2 vessels
};

// min over pairs i < j of |p_i - p_j| (true positions, L); a tie goes to the
// pair that comes first in (i, j) order. A pair with a non-finite distance
// is never the closest (a diverged step is not recorded anyway).
PairSeparation ClosestPair(const std::vector<Eigen::Vector2d>& positions);

// Collisions over a trial, from the per-step closest pairs d(t):
//   min_distance        min over the steps run of d(t), at its first step
//                       and pair (null with < 2 vessels);
//   steps_below_safety  #{t : d(t) < success.safety_distance} (0 when the
//                       distance is 0: a distance is never below 0);
//   collision           steps_below_safety > 0 (with
//                       success.fail_on_collision, not a success).
struct SeparationMetrics {
  std::optional<double> min_distance;
  std::optional<int> step;
  std::array<int, 2> vessels{0, 0};
  int steps_below_safety = 0;
  bool collision() const { return steps_below_safety > 0; }
};

struct TrialMetrics {
  std::optional<int> converged_step;  // first step in band; null if none
  double final_formation_error = 0.0;
  std::optional<double> peak_formation_error;  // max E from the converged step on
  double rms_formation_error = 0.0;             // over [settle_within, steps)
  std::vector<Excursion> excursions;            // after the converged step
  int false_alarms = 0;
  int isolated_vessels = 0;  // followers with no healthy sender at the end
  bool diverged = false;
  bool success = false;
  bool post_verification = false;  // detection figures are meaningful
  std::vector<FaultMetrics> faults;
  RobustnessScores scores;
  // Absent (default) in lines written before collisions were measured.
  SeparationMetrics separation;
  // Only when the scenario has network conditions (NetworkConfig::Active).
  std::optional<NetworkCounts> network;

  // The longest closed excursion, 0 when none; unrecovered() says whether
  // one is still open.
  int longest_excursion() const;
  bool unrecovered() const;
};

// What a trial hands to the metrics.
struct TrialOutcome {
  const std::vector<double>* formation_error = nullptr;  // E(t), t < steps run
  const std::vector<Declaration>* declarations = nullptr;
  bool diverged = false;  // non-finite state, reference or E, or E above `diverged`
  int isolated_vessels = 0;
  // Vessels whose every solve of a layer failed: they ran on the fallback
  // (the warm start) alone, so the trial is not a success whatever E did.
  int vessels_on_fallback = 0;
  const std::vector<PairSeparation>* separation = nullptr;  // per step; null: not measured
};

// SPEC §11 from the formation error series and the declarations; a trial
// with a vessel on its fallback alone is not a success.
TrialMetrics ComputeTrialMetrics(const Scenario& scenario, const TrialOutcome& outcome);

// Shorthand for tests and callers without isolated vessels.
TrialMetrics ComputeTrialMetrics(const Scenario& scenario,
                                 const std::vector<double>& formation_error,
                                 const std::vector<Declaration>& declarations,
                                 bool diverged);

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
