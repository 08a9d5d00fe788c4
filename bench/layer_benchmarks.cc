// Per-layer solve benchmarks: Ceres (the library's solvers) and the dense
// reference solvers on the same recorded instances.
//
// Each benchmark iteration is one pass over a fixed list of recorded
// instances (closed-loop order, closed-loop warm starts), so that every
// instance weighs the same however few iterations a slow benchmark runs; the
// reported time is per pass. Counters, per solve: mean_us, p50_us / p95_us /
// p99_us (steady_clock around each Solve), the same with the time the thread
// was preempted taken out (run_*_us, below), iterations_mean,
// allocs_per_solve (heap allocations), instances, and for the reference
// solvers us_per_iteration (solve time / iterations); items_per_second =
// solves/s. settled_run_p50_us / settled_run_p99_us: the run-time
// percentiles of the instances after the trial's start-up transient
// (kStartupSteps, bench_support.h): at N_p 10 and 20 its few instances are
// the whole-list p99 (bench/README.md).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <vector>

#include "bench_support.h"
#include "base/clock.h"
#include "usvdmpc/layers/lower_layer.h"
#include "usvdmpc/sim/metrics.h"
#include "usvdmpc/layers/reference_solver.h"
#include "usvdmpc/layers/upper_layer.h"

namespace usvdmpc::bench {
namespace {

template <typename Solver, typename Problem, typename Solution>
void RunSolves(benchmark::State& state,
               Solver* solver,
               const std::vector<Problem>& instances,
               size_t settled_from,
               bool per_iteration) {
  Solution solution;
  // One untimed pass, as a sweep's workspace after its first trial: the
  // solver has built its problems and sized its buffers.
  for (const Problem& p : instances) solver->Solve(p, &solution);

  std::vector<double> solve_us, run_us, settled_run_us;
  int64_t iterations = 0;
  uint64_t allocations = 0;
  int64_t preempted = 0;
  for (auto _ : state) {
    for (size_t index = 0; index < instances.size(); ++index) {
      const Problem& p = instances[index];
      const uint64_t a0 = ThreadAllocationCount();
      // The thread's CPU clock is read outside the wall-clock window: it is
      // a system call (about 1.3-2.7 us here) and would inflate the solve.
      // Its window encloses the wall one, so cpu < wall means the thread
      // lost the CPU during the solve (another job ran): that solve's run
      // time is its CPU time (plus the clock's own cost, ~1 us), otherwise
      // its wall time. On this shared 2-core VM that keeps the other jobs
      // out of the tails (bench/README.md).
      const double c0 = ThreadCpuMicroseconds();
      const auto t0 = std::chrono::steady_clock::now();
      solver->Solve(p, &solution);
      const auto t1 = std::chrono::steady_clock::now();
      const double c1 = ThreadCpuMicroseconds();
      allocations += ThreadAllocationCount() - a0;
      const double wall = std::chrono::duration<double, std::micro>(t1 - t0).count();
      solve_us.push_back(wall);
      if (c1 - c0 < wall) ++preempted;
      run_us.push_back(std::min(wall, c1 - c0));
      if (index >= settled_from) settled_run_us.push_back(run_us.back());
      iterations += solution.iterations;
      benchmark::DoNotOptimize(solution.cost);
    }
  }
  const double n = static_cast<double>(solve_us.size());
  double total_us = 0.0, total_run_us = 0.0;
  for (double us : solve_us) total_us += us;
  for (double us : run_us) total_run_us += us;
  state.SetItemsProcessed(static_cast<int64_t>(solve_us.size()));
  state.counters["mean_us"] = total_us / n;
  // The percentile definition of the run and sweep outputs (metrics.h).
  const SampleSummary times = Summarize(solve_us);
  state.counters["p50_us"] = times.p50;
  state.counters["p95_us"] = times.p95;
  state.counters["p99_us"] = times.p99;
  const SampleSummary run = Summarize(run_us);
  state.counters["run_mean_us"] = total_run_us / n;
  state.counters["run_p50_us"] = run.p50;
  state.counters["run_p95_us"] = run.p95;
  state.counters["run_p99_us"] = run.p99;
  if (!settled_run_us.empty()) {
    const SampleSummary settled = Summarize(settled_run_us);
    state.counters["settled_run_p50_us"] = settled.p50;
    state.counters["settled_run_p99_us"] = settled.p99;
  }
  state.counters["preempted_fraction"] = static_cast<double>(preempted) / n;
  state.counters["iterations_mean"] = static_cast<double>(iterations) / n;
  state.counters["allocs_per_solve"] = static_cast<double>(allocations) / n;
  state.counters["instances"] = static_cast<double>(instances.size());
  if (per_iteration) {
    state.counters["us_per_iteration"] =
        iterations > 0 ? total_us / static_cast<double>(iterations) : 0.0;
  }
}

void BM_UpperSolve(benchmark::State& state) {
  const int np = static_cast<int>(state.range(0));
  const auto& instances = UpperInstances(np, static_cast<int>(state.range(1)));
  UpperLayerSolver solver(Recorded(np).upper_options);
  RunSolves<UpperLayerSolver, UpperLayerProblem, UpperLayerSolution>(
      state, &solver, instances, UpperSettledFrom(np), false);
}

void BM_UpperReference(benchmark::State& state) {
  const int np = static_cast<int>(state.range(0));
  const auto& instances = UpperInstances(np, static_cast<int>(state.range(1)));
  UpperReferenceSolver solver(Recorded(np).upper_options);
  RunSolves<UpperReferenceSolver, UpperLayerProblem, UpperLayerSolution>(
      state, &solver, instances, UpperSettledFrom(np), true);
}

void BM_LowerSolve(benchmark::State& state) {
  const int np = static_cast<int>(state.range(0));
  const RecordedProblems& r = Recorded(np);
  LowerLayerSolver solver(r.model, r.lower_options);
  RunSolves<LowerLayerSolver, LowerLayerProblem, LowerLayerSolution>(
      state, &solver, r.lower, LowerSettledFrom(np), false);
}

void BM_LowerReference(benchmark::State& state) {
  const int np = static_cast<int>(state.range(0));
  const RecordedProblems& r = Recorded(np);
  LowerReferenceSolver solver(r.model, r.lower_options);
  RunSolves<LowerReferenceSolver, LowerLayerProblem, LowerLayerSolution>(
      state, &solver, r.lower, LowerSettledFrom(np), true);
}

BENCHMARK(BM_UpperSolve)
    ->ArgsProduct({{3, 5, 10, 20}, {0, 1, 2, 3}})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LowerSolve)->Arg(3)->Arg(5)->Arg(10)->Arg(20)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_UpperReference)
    ->ArgsProduct({{3, 5, 10, 20}, {0, 1, 2, 3}})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LowerReference)->Arg(3)->Arg(5)->Arg(10)->Arg(20)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace usvdmpc::bench
