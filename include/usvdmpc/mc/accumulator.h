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

struct LayerTotals {
  long long solves = 0;
  long long iterations = 0;
  long long failures = 0;
  long long not_converged = 0;
  long long reference_solves = 0;  // `reference` backend; written only when > 0
  long long fallbacks = 0;         // of those, solved again by Ceres
};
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

class CellAccumulator {
 public:
  CellAccumulator();

  // A finished trial's metrics and solver totals (any status).
  void Add(const TrialRecord& trial);
  // Its solve times: trial lines carry none, so a resumed sweep's times
  // cover only the trials run in that process.
  void AddTiming(const TrialTiming& timing);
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

 private:
  struct Layer {
    LayerTotals totals;
    LogHistogram wall_us{kMicrosecondScale};
  };
  struct Clocks {
    LogHistogram step_cpu_us{kMicrosecondScale};
    LogHistogram step_preempted_us{kMicrosecondScale};
    FixedPointSum cpu_us{kMicrosecondScale.sum_unit};
    FixedPointSum wall_us{kMicrosecondScale.sum_unit};
  };
  struct Error {
    long long trial;
    std::string status, message;
  };
  static constexpr size_t kErrorsKept = 10;

  long long completed_ = 0, invalid_ = 0, failed_ = 0;
  long long successes_ = 0, diverged_ = 0;
  long long pv_trials_ = 0, false_alarm_trials_ = 0, false_alarms_ = 0;
  long long isolated_trials_ = 0, isolated_vessels_ = 0;
  long long excursion_trials_ = 0, unrecovered_trials_ = 0, converged_trials_ = 0;
  long long faults_ = 0, pv_faults_ = 0, detected_ = 0, detected_late_ = 0;
  long long faults_out_of_band_ = 0, recovered_ = 0;
  IntHistogram delay_, late_after_end_, recovery_, out_of_band_, longest_excursion_;
  IntHistogram converged_step_;
  LogHistogram peak_{kLengthScale}, final_{kLengthScale}, rms_{kLengthScale},
      fault_peak_{kLengthScale};
  // Collisions: the trial's minimum separation, its steps below the safety
  // distance, and how many trials had any.
  long long collision_trials_ = 0;
  LogHistogram min_separation_{kLengthScale};
  IntHistogram steps_below_safety_;
  // The network's channel (TrialMetrics::network), summed over the trials
  // that had network conditions.
  long long network_trials_ = 0, messages_ = 0, lost_ = 0, delayed_ = 0, stale_ = 0;
  Layer upper_, lower_;
  Clocks clocks_;
  std::vector<Error> errors_;  // the lowest trial indices, at most kErrorsKept
};

}  // namespace usvdmpc
