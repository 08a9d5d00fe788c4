// The order in which a sweep's trials are handed out (internal to the
// runners: sweep_runner.cc, sweep_mpi.cc).
#pragma once

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <vector>

#include "usvdmpc/mc/accumulator.h"
#include "usvdmpc/mc/sweep.h"
#include "usvdmpc/mc/sweep_runner.h"

namespace usvdmpc::internal {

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

  enum class Take { kGot, kWait, kDone };

  // A trial to run, without waiting: kWait when nothing is ready now but a
  // block still out may open another (a stopping rule), kDone when the share
  // is handed out (or the run is stopping).
  Take TryNext(long long* index) {
    std::lock_guard<std::mutex> lock(mutex_);
    return TakeLocked(index);
  }

  // The same, waiting while the answer would be kWait.
  bool Next(long long* index) {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      const Take take = TakeLocked(index);
      if (take != Take::kWait) return take == Take::kGot;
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
  Take TakeLocked(long long* index) {
    if (!options_.only.empty()) {
      if (Stopped() || only_next_ >= options_.only.size()) return Take::kDone;
      *index = options_.only[only_next_++];
      return Take::kGot;
    }
    if (Stopped()) return Take::kDone;
    while (!ready_.empty()) {
      const long long c = ready_.front();
      Cell& cell = cells_[static_cast<size_t>(c)];
      while (cell.next < cell.block_end && !Runnable(c * trials_ + cell.next)) ++cell.next;
      if (cell.next < cell.block_end) {
        *index = c * trials_ + cell.next++;
        ++cell.outstanding;
        return Take::kGot;
      }
      ready_.pop_front();
      cell.in_ready = false;
      // Everything of the block handed out: it closes when the last one is
      // back (now, if none is out).
      if (cell.outstanding == 0) CloseBlock(c);
    }
    // Under a stopping rule, blocks still out may open new ones.
    return open_blocks_ == 0 || !spec_.stop ? Take::kDone : Take::kWait;
  }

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

}  // namespace usvdmpc::internal
