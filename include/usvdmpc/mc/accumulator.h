// What a sweep keeps of its trials: one CellAccumulator per cell, built from
// the trials' metrics (SPEC §11) and solve times, mergeable exactly and in any
// order (statistics.h), serialised in the summary as `cells[].state`.
// Memory is O(cells): no trial is held once it has been added.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "usvdmpc/sim/metrics.h"
#include "usvdmpc/sim/simulation.h"
#include "usvdmpc/io/run_output.h"
#include "usvdmpc/mc/statistics.h"

namespace usvdmpc {

enum class TrialStatus {
  kNotRun,     // not in the subset asked for
  kCompleted,  // ran; metrics valid
  kInvalid,    // its drawn scenario failed validation; not run
  kFailed,     // an exception escaped the trial (an internal error)
};
const char* ToString(TrialStatus s);

// The solver totals of each layer (LayerTotals), under solver.upper and
// solver.lower, and whether the field is the `reference` backend's: those
// are written only when that backend ran (AddBackendCounts) and read only
// when present.
#define USVDMPC_LAYER_TOTALS(X) \
  X(solves, false)              \
  X(iterations, false)          \
  X(failures, false)            \
  X(not_converged, false)       \
  X(reference_solves, true)     \
  X(fallbacks, true)

struct LayerTotals {
  long long solves = 0;
  long long iterations = 0;
  long long failures = 0;
  long long not_converged = 0;
  long long reference_solves = 0;  // `reference` backend; written only when > 0
  long long fallbacks = 0;         // of those, solved again by Ceres
};
// Every field is a row of USVDMPC_LAYER_TOTALS.
#define USVDMPC_COUNT_ROW(field, backend) +1
static_assert(sizeof(LayerTotals) == (0 USVDMPC_LAYER_TOTALS(USVDMPC_COUNT_ROW)) * sizeof(long long),
              "a LayerTotals field without its row in USVDMPC_LAYER_TOTALS");
#undef USVDMPC_COUNT_ROW
LayerTotals TotalsOf(const LayerSolveRecord& record);

// What a sweep keeps of one trial once the trial is over: everything a
// trials.jsonl line carries apart from the scenario (time series dropped).
struct TrialRecord {
  long long cell = 0;
  long long trial = 0;
  TrialStatus status = TrialStatus::kNotRun;
  std::string error;  // kInvalid / kFailed
  TrialMetrics metrics;
  LayerTotals upper, lower;
};

// The solve times of one trial, for the accumulator: wall time per solve and
// CPU and preempted time per step.
struct TrialTiming {
  const LayerSolveRecord* upper = nullptr;
  const LayerSolveRecord* lower = nullptr;
  const StepTiming* steps = nullptr;
};

// The counters of a CellAccumulator, one row each: the member, the section
// of `cells[].state` it is written under and its key there. The members are
// declared from these lists and Merge, State and FromState are generated from
// them (src/mc/accumulator.cc), so a counter added here is merged, saved and
// restored without another edit; Add and Statistics say what each means, and
// tests/accumulator_table_test.cc checks Add against the lists.
//
// Counts (long long).
#define USVDMPC_CELL_COUNTS(X)                                \
  X(completed_, "counts", "completed")                        \
  X(invalid_, "counts", "invalid")                            \
  X(failed_, "counts", "failed")                              \
  X(successes_, "counts", "successes")                        \
  X(diverged_, "counts", "diverged")                          \
  X(pv_trials_, "counts", "pv_trials")                        \
  X(false_alarm_trials_, "counts", "false_alarm_trials")      \
  X(false_alarms_, "counts", "false_alarms")                  \
  X(isolated_trials_, "counts", "isolated_trials")            \
  X(isolated_vessels_, "counts", "isolated_vessels")          \
  X(excursion_trials_, "counts", "excursion_trials")          \
  X(unrecovered_trials_, "counts", "unrecovered_trials")      \
  X(converged_trials_, "counts", "converged_trials")          \
  X(faults_, "counts", "faults")                              \
  X(pv_faults_, "counts", "pv_faults")                        \
  X(detected_, "counts", "detected")                          \
  X(detected_late_, "counts", "detected_late")                \
  X(faults_out_of_band_, "counts", "faults_out_of_band")      \
  X(recovered_, "counts", "recovered")                        \
  /* Trials with any collision. */                            \
  X(collision_trials_, "separation", "collision_trials")      \
  /* The network's channel (TrialMetrics::network), summed */ \
  /* over the trials that had network conditions. */          \
  X(network_trials_, "network", "trials")                     \
  X(messages_, "network", "messages")                         \
  X(lost_, "network", "lost")                                 \
  X(delayed_, "network", "delayed")                           \
  X(stale_, "network", "stale")
// Histograms of steps (IntHistogram).
#define USVDMPC_CELL_STEP_HISTOGRAMS(X)                         \
  X(delay_, "steps", "detection_delay")                         \
  X(late_after_end_, "steps", "late_after_end")                 \
  X(recovery_, "steps", "recovery_steps")                       \
  X(out_of_band_, "steps", "out_of_band_steps")                 \
  X(longest_excursion_, "steps", "longest_excursion")           \
  X(converged_step_, "steps", "converged_step")                 \
  X(steps_below_safety_, "separation", "steps_below_safety")
// Histograms on a log scale (LogHistogram), with their scale.
#define USVDMPC_CELL_LOG_HISTOGRAMS(X)                                       \
  X(peak_, "formation_error", "peak", kLengthScale)                          \
  X(final_, "formation_error", "final", kLengthScale)                        \
  X(rms_, "formation_error", "rms", kLengthScale)                            \
  X(fault_peak_, "formation_error", "fault_peak", kLengthScale)              \
  /* The trial's minimum separation. */                                      \
  X(min_separation_, "separation", "min_distance", kLengthScale)             \
  /* CPU and preempted time per step. */                                     \
  X(step_cpu_us_, "timing", "step_cpu_us", kMicrosecondScale)                \
  X(step_preempted_us_, "timing", "step_preempted_us", kMicrosecondScale)
// Fixed-point sums (FixedPointSum), with their unit.
#define USVDMPC_CELL_SUMS(X)                                     \
  X(cpu_us_, "timing", "cpu_us", kMicrosecondScale.sum_unit)     \
  X(wall_us_, "timing", "wall_us", kMicrosecondScale.sum_unit)
// How a CellAccumulator keeps what it cannot count: the first errors.
struct CellAccumulatorOptions {
  // The invalid and failed trials kept with their message, the lowest trial
  // indices first (trials.jsonl has them all), in [0, kMaxErrorsKept].
  long long errors_kept = 10;
  static constexpr long long kMaxErrorsKept = 1000;

  // Throws std::invalid_argument naming the field and its range.
  void Validate() const;
};

class CellAccumulator {
 public:
  CellAccumulator();
  // Throws std::invalid_argument for options out of range (Validate).
  explicit CellAccumulator(const CellAccumulatorOptions& options);

  // A finished trial's metrics and solver totals (any status).
  void Add(const TrialRecord& trial);
  // Its solve times: trial lines carry none, so a resumed sweep's times
  // cover only the trials run in that process.
  void AddTiming(const TrialTiming& timing);
  // Keeps this accumulator's options (a state read back has the defaults).
  void Merge(const CellAccumulator& other);

  // The exact state (`cells[].state`), and back. FromState throws
  // InputError naming `source` and `path` for a malformed state.
  nlohmann::json State() const;
  static CellAccumulator FromState(const nlohmann::json& state,
                                   const std::string& source,
                                   const std::string& path);

  // The cell's statistics for usvdmpc.summary/2 (everything of a cell but
  // its params and state).
  nlohmann::json Statistics() const;

  long long trials() const { return completed_; }  // completed trials
  long long trials_seen() const { return completed_ + invalid_ + failed_; }
  bool post_verification() const { return pv_trials_ > 0; }
  // The counts behind the rates, for ROC curves and stopping rules.
  struct Counts {
    long long trials, successes, pv_trials, false_alarm_trials;
    long long faults, pv_faults, detected, detected_late;
  };
  Counts counts() const;
  const IntHistogram& detection_delay() const { return delay_; }

  // The counters' places in State(), one per row of the lists above (the
  // layers' totals once per layer), in their order: a JSON pointer such as
  // "/counts/completed" or "/solver/upper/solves", and what is there.
  enum class FieldKind { kCount, kStepHistogram, kLogHistogram, kSum };
  struct StateField {
    std::string pointer;
    FieldKind kind;
  };
  static std::vector<StateField> StateFields();

 private:
  struct Table;  // the lists above as member pointers (accumulator.cc)
  struct Layer {
    LayerTotals totals;
    LogHistogram wall_us{kMicrosecondScale};
  };
  struct Error {
    long long trial;
    std::string status, message;
  };
  void KeepErrors();

#define USVDMPC_DECLARE_COUNT(member, section, key) long long member = 0;
  USVDMPC_CELL_COUNTS(USVDMPC_DECLARE_COUNT)
#undef USVDMPC_DECLARE_COUNT
#define USVDMPC_DECLARE_STEPS(member, section, key) IntHistogram member;
  USVDMPC_CELL_STEP_HISTOGRAMS(USVDMPC_DECLARE_STEPS)
#undef USVDMPC_DECLARE_STEPS
#define USVDMPC_DECLARE_LOG(member, section, key, scale) LogHistogram member{scale};
  USVDMPC_CELL_LOG_HISTOGRAMS(USVDMPC_DECLARE_LOG)
#undef USVDMPC_DECLARE_LOG
#define USVDMPC_DECLARE_SUM(member, section, key, unit) FixedPointSum member{unit};
  USVDMPC_CELL_SUMS(USVDMPC_DECLARE_SUM)
#undef USVDMPC_DECLARE_SUM
  Layer upper_, lower_;
  CellAccumulatorOptions options_;
  std::vector<Error> errors_;  // the lowest trial indices, at most options_.errors_kept
};

}  // namespace usvdmpc
