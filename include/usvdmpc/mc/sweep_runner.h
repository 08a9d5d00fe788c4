// Running a sweep (SPEC §12): trials in parallel with OpenMP, each run by
// the one evaluator (evaluator.h: a TrialWorkspace per running trial), each
// finished trial added to its cell's accumulator and handed to an optional
// callback (trials.jsonl), a share of the trials for one shard, already-finished trials skipped (resume), an
// optional sequential stopping rule, and a stop flag for signals.
//
// Determinism: a trial's result depends on (seed, cell, k) alone and the
// accumulators merge exactly, so the cells' statistics are the same for any
// thread count, order, shard split or interruption and resume. Sequential
// stopping takes a cell's trials in blocks of `stop.every`, in index order,
// and decides after each complete block on the trials so far, so where a
// cell stops does not depend on the threads either.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "usvdmpc/mc/accumulator.h"
#include "usvdmpc/mc/sweep.h"

namespace usvdmpc {

// Shard K of N (K 0-based): flat trial indices i = cell·trials + k with
// i mod N = K, or whole cells (cell mod N = K) under a stopping rule, whose
// decisions need all of a cell's trials in one place.
struct Shard {
  long long index = 0;
  long long count = 1;
  bool Owns(const SweepSpec& spec, long long flat_index) const;
};

// Which (cell, trial) pairs have finished already (from trials.jsonl): one
// bit per flat index.
class TrialSet {
 public:
  explicit TrialSet(long long size = 0) : bits_((static_cast<size_t>(size) + 63) / 64, 0) {}
  void Insert(long long i) { bits_[static_cast<size_t>(i) / 64] |= uint64_t{1} << (i % 64); }
  bool Contains(long long i) const {
    return static_cast<size_t>(i) / 64 < bits_.size() &&
           (bits_[static_cast<size_t>(i) / 64] >> (i % 64) & 1) != 0;
  }

 private:
  std::vector<uint64_t> bits_;
};

struct SweepRunOptions {
  int threads = 0;  // 0: OpenMP's default
  // Progress on stderr: a bar redrawn in place on a terminal, a line every
  // few seconds into a file or pipe.
  bool progress = false;
  Shard shard;
  // Flat indices to run (tests of order independence); empty: the shard's.
  std::vector<long long> only;
  // Trials that finished in an earlier run, already in `initial`.
  const TrialSet* done = nullptr;
  // Each finished trial, with its solve records, from the thread that ran
  // it (concurrently: the callee synchronises). Its scenario document is
  // MakeTrialDocument(spec, cell, trial).
  std::function<void(const TrialRecord&, const TrialTiming&)> on_trial;
  // When it becomes true no new trial starts; the ones running finish.
  const std::atomic<bool>* stop = nullptr;
};

struct SweepResult {
  long long cells = 0;
  int trials_per_cell = 0;
  std::vector<CellAccumulator> accumulators;  // per cell
  // Per cell, why it stopped drawing trials under a stopping rule: false
  // when it reached the cap (or has no rule).
  std::vector<bool> stopped_by_rule;
  int threads = 1;
  long long trials_run = 0;  // in this process
  double wall_seconds = 0.0;
  bool complete = true;  // false: interrupted before the share was done
};

// Runs the sweep's trials (the shard's, less `done`), adding each to its
// cell's accumulator, starting from `initial` (per cell; empty: fresh).
// Never throws for a trial's sake: an invalid drawn scenario or an
// exception inside a trial is a record with that status.
SweepResult RunSweep(const SweepSpec& spec,
                     const SweepRunOptions& options = {},
                     std::vector<CellAccumulator> initial = {});

// The rate a stopping rule watches and whether its Wilson interval is narrow
// enough; false while the rate has no denominator.
bool StopRuleMet(const StopRule& rule, const CellAccumulator& cell);

}  // namespace usvdmpc
