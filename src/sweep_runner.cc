#include "usvdmpc/sweep_runner.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <stdexcept>

#include "usvdmpc/scenario_io.h"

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

TrialRecord RunSweepTrial(const SweepSpec& spec,
                          long long cell,
                          long long trial,
                          std::unique_ptr<TrialWorkspace>* workspace,
                          TrialResult* result) {
  TrialRecord record;
  record.cell = cell;
  record.trial = trial;
  try {
    Scenario scenario;
    try {
      const TrialDocument doc = MakeTrialDocument(spec, cell, static_cast<uint64_t>(trial));
      scenario = ScenarioFromJson(doc.scenario, spec.source);
    } catch (const InputError& e) {
      record.status = TrialStatus::kInvalid;
      record.error = e.json_path().empty() ? e.message() : e.json_path() + ": " + e.message();
      return record;
    }
    if (!*workspace) *workspace = std::make_unique<TrialWorkspace>();
    TrialOptions options;
    options.seed = spec.seed;
    options.trial_index = static_cast<uint64_t>(trial);
    options.record_trace = false;
    *result = RunTrial(scenario, options, workspace->get());
    record.metrics = result->metrics;
    record.upper = TotalsOf(result->upper);
    record.lower = TotalsOf(result->lower);
    record.status = TrialStatus::kCompleted;
  } catch (const std::exception& e) {
    record.status = TrialStatus::kFailed;
    record.error = e.what();
    workspace->reset();  // its solvers may be in any state now
  } catch (...) {
    record.status = TrialStatus::kFailed;
    record.error = "unknown exception";
    workspace->reset();
  }
  return record;
}

namespace {

// Hands out flat trial indices: cell by cell in index order, each cell's
// trials in index order, skipping what another shard owns or an earlier run
// finished. Under a stopping rule a cell's trials come in blocks; the next
// block opens only once the previous one has finished and the rule still
// asks for more (the workers wait meanwhile if nothing else is ready).
class Scheduler {
 public:
  Scheduler(const SweepSpec& spec,
            const SweepRunOptions& options,
            std::vector<CellAccumulator>* accumulators,
            std::vector<std::mutex>* stripes,
            std::vector<bool>* stopped_by_rule)
      : spec_(spec),
        options_(options),
        trials_(spec.trials),
        accumulators_(*accumulators),
        stripes_(*stripes),
        stopped_by_rule_(*stopped_by_rule),
        cells_(static_cast<size_t>(CellCount(spec))) {
    if (!options.only.empty()) return;
    const long long block = spec.stop ? spec.stop->every : trials_;
    for (long long c = 0; c < static_cast<long long>(cells_.size()); ++c) {
      Cell& cell = cells_[static_cast<size_t>(c)];
      cell.block_end = std::min<long long>(block, trials_);
      cell.block_open = true;
      cell.in_ready = true;
      ready_.push_back(c);
    }
    open_blocks_ = static_cast<long long>(cells_.size());
  }

  // The number of trials this run may start (the cap under a stopping rule).
  long long Planned() const {
    if (!options_.only.empty()) return static_cast<long long>(options_.only.size());
    long long n = 0;
    const long long total = static_cast<long long>(cells_.size()) * trials_;
    for (long long i = 0; i < total; ++i) n += Runnable(i) ? 1 : 0;
    return n;
  }

  bool Next(long long* index) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (!options_.only.empty()) {
      if (Stopped() || only_next_ >= options_.only.size()) return false;
      *index = options_.only[only_next_++];
      return true;
    }
    for (;;) {
      if (Stopped()) return false;
      while (!ready_.empty()) {
        const long long c = ready_.front();
        Cell& cell = cells_[static_cast<size_t>(c)];
        while (cell.next < cell.block_end && !Runnable(c * trials_ + cell.next)) ++cell.next;
        if (cell.next < cell.block_end) {
          *index = c * trials_ + cell.next++;
          ++cell.outstanding;
          return true;
        }
        ready_.pop_front();
        cell.in_ready = false;
        // Everything of the block handed out: it closes when the last one
        // is back (now, if none is out).
        if (cell.outstanding == 0) CloseBlock(c);
      }
      // Under a stopping rule, blocks still out may open new ones.
      if (open_blocks_ == 0 || !spec_.stop) return false;
      wake_.wait_for(lock, std::chrono::milliseconds(100));
    }
  }

  void Finished(long long index) {
    if (!options_.only.empty()) return;
    std::lock_guard<std::mutex> lock(mutex_);
    const long long c = index / trials_;
    Cell& cell = cells_[static_cast<size_t>(c)];
    --cell.outstanding;
    if (cell.outstanding == 0 && !cell.in_ready) CloseBlock(c);
  }

  // Wakes the waiting workers after the stop flag was set or a callback
  // failed.
  void Interrupt() {
    std::lock_guard<std::mutex> lock(mutex_);
    interrupted_ = true;
    wake_.notify_all();
  }

  // Every trial of the share has been handed out and is back.
  bool Exhausted() const {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!options_.only.empty()) return only_next_ >= options_.only.size();
    return open_blocks_ == 0;
  }

 private:
  struct Cell {
    long long next = 0;       // next trial index to consider
    long long block_end = 0;  // end of the open block (exclusive)
    long long outstanding = 0;
    bool block_open = false;
    bool in_ready = false;
  };

  bool Runnable(long long i) const {
    return options_.shard.Owns(spec_, i) && !(options_.done && options_.done->Contains(i));
  }
  bool Stopped() const {
    return interrupted_ || (options_.stop && options_.stop->load(std::memory_order_relaxed));
  }

  // Every trial of the open block is back: open the next one unless the cap
  // is reached or the rule is met. Called with mutex_ held, once per block.
  void CloseBlock(long long c) {
    Cell& cell = cells_[static_cast<size_t>(c)];
    if (!cell.block_open) return;
    cell.block_open = false;
    --open_blocks_;
    bool more = spec_.stop && cell.block_end < trials_;
    if (more) {
      std::lock_guard<std::mutex> stripe(stripes_[static_cast<size_t>(c) % stripes_.size()]);
      if (StopRuleMet(*spec_.stop, accumulators_[static_cast<size_t>(c)])) {
        more = false;
        stopped_by_rule_[static_cast<size_t>(c)] = true;
      }
    }
    if (more) {
      cell.block_end = std::min<long long>(cell.block_end + spec_.stop->every, trials_);
      cell.block_open = true;
      ++open_blocks_;
      cell.in_ready = true;
      ready_.push_back(c);
    }
    wake_.notify_all();
  }

  const SweepSpec& spec_;
  const SweepRunOptions& options_;
  const long long trials_;
  std::vector<CellAccumulator>& accumulators_;
  std::vector<std::mutex>& stripes_;
  std::vector<bool>& stopped_by_rule_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::vector<Cell> cells_;
  std::deque<long long> ready_;
  long long open_blocks_ = 0;
  size_t only_next_ = 0;
  bool interrupted_ = false;
};

}  // namespace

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
  Scheduler scheduler(spec, options, &result.accumulators, &stripes, &result.stopped_by_rule);

  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  ProgressReporter progress(scheduler.Planned(), options.progress);
  std::mutex error_mutex;
  std::exception_ptr callback_error;
  long long trials_run = 0;
  int used_threads = 1;
  const auto start = std::chrono::steady_clock::now();
#pragma omp parallel num_threads(threads) reduction(+ : trials_run)
  {
#pragma omp single
    used_threads = omp_get_num_threads();
    // Created lazily inside the trial's try block, so that a failure to
    // build one is a failed trial and not an exception leaving the region.
    std::unique_ptr<TrialWorkspace> workspace;
    TrialResult trial_result;
    long long index = 0;
    while (scheduler.Next(&index)) {
      const long long cell = index / spec.trials;
      const TrialRecord record =
          RunSweepTrial(spec, cell, index % spec.trials, &workspace, &trial_result);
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
