// Per-layer solve benchmarks: Ceres (the library's solvers) and the dense
// reference solvers on the same recorded instances.
//
// Each benchmark iteration is one pass over a fixed list of recorded
// instances (closed-loop order, closed-loop warm starts), so that every
// instance weighs the same however few iterations a slow benchmark runs; the
// reported time is per pass. Counters, per solve: mean_us, p50_us / p95_us /
// p99_us (steady_clock around each Solve), iterations_mean, allocs_per_solve
// (heap allocations), instances, and for the reference solvers
// us_per_iteration (solve time / iterations); items_per_second = solves/s.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdint>
#include <vector>

#include "bench_support.h"
#include "usvdmpc/metrics.h"
#include "usvdmpc/lower_layer.h"
#include "usvdmpc/reference_solver.h"
#include "usvdmpc/upper_layer.h"

namespace usvdmpc::bench {
namespace {

template <typename Solver, typename Problem, typename Solution>
void RunSolves(benchmark::State& state,
               Solver* solver,
               const std::vector<Problem>& instances,
               bool per_iteration) {
  Solution solution;
  // One untimed pass, as a sweep's workspace after its first trial: the
  // solver has built its problems and sized its buffers.
  for (const Problem& p : instances) solver->Solve(p, &solution);

  std::vector<double> solve_us;
  int64_t iterations = 0;
  uint64_t allocations = 0;
  for (auto _ : state) {
    for (const Problem& p : instances) {
      const uint64_t a0 = ThreadAllocationCount();
      const auto t0 = std::chrono::steady_clock::now();
      solver->Solve(p, &solution);
      const auto t1 = std::chrono::steady_clock::now();
      allocations += ThreadAllocationCount() - a0;
      solve_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      iterations += solution.iterations;
      benchmark::DoNotOptimize(solution.cost);
    }
  }
  const double n = static_cast<double>(solve_us.size());
  double total_us = 0.0;
  for (double us : solve_us) total_us += us;
  state.SetItemsProcessed(static_cast<int64_t>(solve_us.size()));
  state.counters["mean_us"] = total_us / n;
  // The percentile definition of the run and sweep outputs (metrics.h).
  const SampleSummary times = Summarize(solve_us);
  state.counters["p50_us"] = times.p50;
  state.counters["p95_us"] = times.p95;
  state.counters["p99_us"] = times.p99;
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
  RunSolves<UpperLayerSolver, UpperLayerProblem, UpperLayerSolution>(state, &solver, instances,
                                                                     false);
}

void BM_UpperReference(benchmark::State& state) {
  const int np = static_cast<int>(state.range(0));
  const auto& instances = UpperInstances(np, static_cast<int>(state.range(1)));
  UpperReferenceSolver solver(Recorded(np).upper_options);
  RunSolves<UpperReferenceSolver, UpperLayerProblem, UpperLayerSolution>(state, &solver, instances,
                                                                         true);
}

void BM_LowerSolve(benchmark::State& state) {
  const int np = static_cast<int>(state.range(0));
  const RecordedProblems& r = Recorded(np);
  LowerLayerSolver solver(r.model, r.lower_options);
  RunSolves<LowerLayerSolver, LowerLayerProblem, LowerLayerSolution>(state, &solver, r.lower,
                                                                     false);
}

void BM_LowerReference(benchmark::State& state) {
  const int np = static_cast<int>(state.range(0));
  const RecordedProblems& r = Recorded(np);
  LowerReferenceSolver solver(r.model, r.lower_options);
  RunSolves<LowerReferenceSolver, LowerLayerProblem, LowerLayerSolution>(state, &solver, r.lower,
                                                                         true);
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
