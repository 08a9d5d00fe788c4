#include "usvdmpc/mc/sweep_runner.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <stdexcept>

#include "usvdmpc/mc/evaluator.h"
#include "mc/progress.h"
#include "mc/sweep_scheduler.h"

namespace usvdmpc {

using nlohmann::json;

bool Shard::Owns(const SweepSpec& spec, long long flat_index) const {
  if (count <= 1) return true;
  if (spec.stop) return (flat_index / spec.trials) % count == index;
  return flat_index % count == index;
}

bool StopRuleMet(const StopRule& rule, const CellAccumulator& cell) {
  const CellAccumulator::Counts c = cell.counts();
  long long x = 0, n = 0;
  if (rule.rate == "success") {
    x = c.successes;
    n = c.trials;
  } else if (rule.rate == "detection") {
    x = c.detected;
    n = c.pv_faults;
  } else if (rule.rate == "late_detection") {
    x = c.detected_late;
    n = c.pv_faults;
  } else {  // false_alarm
    x = c.false_alarm_trials;
    n = c.pv_trials;
  }
  if (n <= 0) return false;
  const auto ci = WilsonInterval(x, n);
  return ci[1] - ci[0] <= rule.ci_width;
}

SweepResult RunSweep(const SweepSpec& spec,
                     const SweepRunOptions& options,
                     std::vector<CellAccumulator> initial) {
  SweepResult result;
  result.cells = CellCount(spec);
  result.trials_per_cell = spec.trials;
  const long long total = result.cells * spec.trials;
  for (long long index : options.only) {
    if (index < 0 || index >= total) {
      throw std::invalid_argument("RunSweep: trial index " + std::to_string(index) +
                                  " outside [0, " + std::to_string(total) + ")");
    }
  }
  if (initial.empty()) initial.resize(static_cast<size_t>(result.cells));
  if (static_cast<long long>(initial.size()) != result.cells) {
    throw std::invalid_argument("RunSweep: one initial accumulator per cell");
  }
  result.accumulators = std::move(initial);
  result.stopped_by_rule.assign(static_cast<size_t>(result.cells), false);
  // Accumulators are shared by the threads behind striped locks: adding a
  // trial is a few hundred histogram increments, ~10^-3 of the trial.
  std::vector<std::mutex> stripes(64);
  internal::Scheduler scheduler(spec, options, &result.accumulators, &stripes,
                                &result.stopped_by_rule);

  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  TrialEvaluator evaluator;  // a workspace per trial running at a time
  ProgressReporter progress(scheduler.Planned(),
                            ProgressReporter::ModeFor(options.progress, stderr));
  std::mutex error_mutex;
  std::exception_ptr callback_error;
  long long trials_run = 0;
  int used_threads = 1;
  const auto start = std::chrono::steady_clock::now();
#pragma omp parallel num_threads(threads) reduction(+ : trials_run)
  {
#pragma omp single
    used_threads = omp_get_num_threads();
    TrialResult trial_result;
    long long index = 0;
    while (scheduler.Next(&index)) {
      const long long cell = index / spec.trials;
      const TrialRecord record =
          evaluator.EvaluateSweepTrial(spec, cell, index % spec.trials, &trial_result);
      TrialTiming timing;
      if (record.status == TrialStatus::kCompleted) {
        timing.upper = &trial_result.upper;
        timing.lower = &trial_result.lower;
        timing.steps = &trial_result.timing;
      }
      {
        std::lock_guard<std::mutex> lock(stripes[static_cast<size_t>(cell) % stripes.size()]);
        CellAccumulator& acc = result.accumulators[static_cast<size_t>(cell)];
        acc.Add(record);
        acc.AddTiming(timing);
      }
      if (options.on_trial) {
        try {
          options.on_trial(record, timing);
        } catch (...) {
          std::lock_guard<std::mutex> lock(error_mutex);
          if (!callback_error) callback_error = std::current_exception();
          scheduler.Interrupt();
        }
      }
      ++trials_run;
      scheduler.Finished(index);
      progress.Done();
    }
  }
  result.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  progress.Finish();
  if (callback_error) std::rethrow_exception(callback_error);
  result.threads = used_threads;
  result.trials_run = trials_run;
  result.complete = scheduler.Exhausted();
  return result;
}

}  // namespace usvdmpc
