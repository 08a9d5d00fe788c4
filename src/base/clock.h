// The two clocks solve times are read on (SPEC §11): wall time, cheap
// (about 25 ns a read here) but counting any time the thread was preempted,
// and the thread's CPU time, which preemption cannot inflate but which costs
// about 1.3 µs a read on this VM (a system call) — more than half of the
// reference solver's whole upper solve. So wall time is read around every
// solve, CPU time once per step (simulation.h StepTiming).
#pragma once

#include <time.h>

#include <chrono>

namespace usvdmpc {

inline double WallMicroseconds() {
  return std::chrono::duration<double, std::micro>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

inline double ThreadCpuMicroseconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

}  // namespace usvdmpc
