// Progress of a long parallel job on stderr (SPEC §14 `sweep`): a bar
// redrawn in place when stderr is a terminal, plain lines every few seconds
// when it is a file or pipe (logs stay readable), nothing when disabled.
// Internal to the runners (sweep_runner.cc, sweep_mpi.cc): a library user
// asks for it with SweepRunOptions::progress.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>

namespace usvdmpc {

class ProgressReporter {
 public:
  enum class Mode { kNone, kTerminal, kLines };

  // kTerminal when `enabled` and `stream` is a terminal, kLines when enabled
  // otherwise, kNone when disabled.
  static Mode ModeFor(bool enabled, std::FILE* stream);

  ProgressReporter(long long total, Mode mode, std::FILE* stream = stderr);
  ~ProgressReporter();
  ProgressReporter(const ProgressReporter&) = delete;
  ProgressReporter& operator=(const ProgressReporter&) = delete;

  // Records one finished unit; safe from any thread. At most one thread
  // draws at a time, and only when the redraw interval has passed, so the
  // cost per call is one atomic increment and one clock read.
  void Done();

  // Draws the final state (terminal: and ends the line). Idempotent.
  void Finish();

 private:
  void Draw(long long done, bool final);
  int64_t NowNs() const;

  const long long total_;
  const Mode mode_;
  std::FILE* const stream_;
  const std::chrono::steady_clock::time_point start_;
  const int64_t interval_ns_;  // 0.1 s on a terminal, 5 s for lines
  std::atomic<long long> done_{0};
  std::atomic<int64_t> next_draw_ns_;
  std::atomic<bool> finished_{false};
};

}  // namespace usvdmpc
