// Shared pieces of the benchmarks: the recorded instances (one trial of the
// paper fault scenario per N_p, cached), per-solve percentiles, and a count
// of heap allocations.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "support/bench_instances.h"
#include "usvdmpc/model/scenario.h"

namespace usvdmpc::bench {

// The paper fault scenario (experiments/paper_faults.json), loaded once.
const Scenario& PaperScenario();

// The problems of one paper fault trial at N_p = np (N_c = np - 1), recorded
// on first use and kept for the life of the process.
const RecordedProblems& Recorded(int np);

// Follower upper problems with exactly `neighbours` neighbours (seeded).
const std::vector<UpperLayerProblem>& UpperInstances(int np, int neighbours);

// Every lower problem of the trial.
const std::vector<LowerLayerProblem>& LowerInstances(int np);

// The recorded trial's start-up transient: its first steps, where the fleet
// leaves its initial poses (a 1-rad heading error) on saturated inputs. At
// N_p 20 these steps take Ceres 70-300 iterations per upper solve against at
// most 7 from step 2 on (bench/README.md).
constexpr int kStartupSteps = 2;

// Index of the first instance after the start-up transient in
// UpperInstances(np, *) and LowerInstances(np) (both are in step order).
size_t UpperSettledFrom(int np);
size_t LowerSettledFrom(int np);

// Heap allocations (malloc, calloc, realloc, and so operator new) made by
// this thread so far; 0 where the allocator cannot be counted (not glibc, or
// under AddressSanitizer).
uint64_t ThreadAllocationCount();

}  // namespace usvdmpc::bench
