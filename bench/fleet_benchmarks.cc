// Whole-loop benchmarks on the paper fault scenario (kinematic plant, no
// per-step trace, as in a sweep): one fleet step, one 50-step trial (also per
// horizon), and the trial throughput of an OpenMP loop with one workspace per
// thread.
#include <benchmark/benchmark.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <memory>
#include <vector>

#include "bench_support.h"
#include "support/bench_instances.h"
#include "base/clock.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc::bench {
namespace {

TrialOptions SweepTrialOptions(uint64_t trial_index) {
  TrialOptions o;
  o.seed = 1;
  o.trial_index = trial_index;
  o.record_trace = false;
  return o;
}

// The paper scenario with a generated wedge of n vessels 1 L apart
// (formation.shape), each follower listening to its 2 nearest slots ahead
// with 1 backup, starting within 0.3 L and 0.2 rad of its slot.
Scenario WedgeFleet(int n) {
  nlohmann::json doc = ReadJsonFile(USVDMPC_BENCH_SCENARIO);
  doc.erase("faults");
  SetScenarioPath(&doc, "formation.shape", "wedge", "bench");
  SetScenarioPath(&doc, "formation.n", n, "bench");
  SetScenarioPath(&doc, "formation.spacing", 1.0, "bench");
  SetScenarioPath(&doc, "initial.near_slots.spread", 0.3, "bench");
  SetScenarioPath(&doc, "initial.near_slots.heading", 0.2, "bench");
  SetScenarioPath(&doc, "initial.near_slots.seed", 3, "bench");
  return ScenarioFromJson(doc, "bench");
}

// One step of a fleet of N vessels (range(0)), both layers: the cost of a
// step against fleet size. A finished trial is replaced by a new one outside
// the timed region.
void BM_FleetStep(benchmark::State& state) {
  const Scenario s = WedgeFleet(static_cast<int>(state.range(0)));
  TrialWorkspace workspace;
  RunTrial(s, SweepTrialOptions(0), &workspace);  // builds the layer problems
  auto sim = std::make_unique<FleetSimulation>(s, SweepTrialOptions(0), &workspace);
  for (auto _ : state) {
    if (!sim->Step()) {
      state.PauseTiming();
      sim = std::make_unique<FleetSimulation>(s, SweepTrialOptions(0), &workspace);
      state.ResumeTiming();
    }
  }
}

void BM_Trial(benchmark::State& state) {
  const Scenario& s = PaperScenario();
  TrialWorkspace workspace;
  RunTrial(s, SweepTrialOptions(0), &workspace);
  uint64_t k = 0;
  for (auto _ : state) {
    TrialResult r = RunTrial(s, SweepTrialOptions(k++), &workspace);
    benchmark::DoNotOptimize(r.steps_run);
  }
}

// Both layers on the Ceres backend (0) or the reference backend (1).
void SetBackend(Scenario* s, int64_t backend) {
  s->upper.solver = backend == 0 ? SolverBackend::kCeres : SolverBackend::kReference;
  s->lower.solver = s->upper.solver;
}

// One 50-step trial at N_p = range(0), both layers on that horizon, with
// N_c = 4 (range(1) = 0; N_c = N_p for N_p < 4) or N_c = N_p - 1 (range(1) =
// 1, the instances of the solve benchmarks), both layers on the Ceres
// backend (range(2) = 0) or the reference backend (range(2) = 1, Ceres as
// its fallback; fallbacks_per_trial counts those). The time to read is cpu_time
// (the thread's CPU clock over the iterations: other jobs on this shared
// machine do not inflate it); cpu_us_per_step is the same per step.
void BM_TrialHorizon(benchmark::State& state) {
  const int np = static_cast<int>(state.range(0));
  Scenario s = PaperScenario();
  s.horizon.np = np;
  s.horizon.nc = state.range(1) == 0 ? std::min(4, np) : BenchControlHorizon(np);
  s.lower.np.reset();
  s.lower.nc.reset();
  SetBackend(&s, state.range(2));
  TrialWorkspace workspace;
  RunTrial(s, SweepTrialOptions(0), &workspace);
  uint64_t k = 0;
  double cpu_us = 0.0;
  int64_t steps = 0, fallbacks = 0, trials = 0;
  for (auto _ : state) {
    TrialResult r = RunTrial(s, SweepTrialOptions(k++), &workspace);
    cpu_us += r.timing.cpu_us_total;
    steps += r.steps_run;
    fallbacks += r.upper.fallbacks + r.lower.fallbacks;
    ++trials;
  }
  state.counters["nc"] = s.horizon.nc;
  state.counters["fallbacks_per_trial"] =
      trials > 0 ? static_cast<double>(fallbacks) / static_cast<double>(trials) : 0.0;
  state.counters["cpu_us_per_step"] = steps > 0 ? cpu_us / static_cast<double>(steps) : 0.0;
}

// trials_per_second = trials / wall time of the parallel loops, measured
// here: the library's rate counters divide by the main thread's CPU time.
void BM_SweepThroughput(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  Scenario s = PaperScenario();
  SetBackend(&s, state.range(1));
  std::vector<std::unique_ptr<TrialWorkspace>> workspaces;
  for (int i = 0; i < threads; ++i) {
    workspaces.push_back(std::make_unique<TrialWorkspace>());
    RunTrial(s, SweepTrialOptions(0), workspaces.back().get());
  }
  const int batch = 4 * threads;  // trials per benchmark iteration
  int64_t trials = 0;
  double wall_s = 0.0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
    for (int k = 0; k < batch; ++k) {
      TrialResult r = RunTrial(s, SweepTrialOptions(static_cast<uint64_t>(trials + k)),
                               workspaces[static_cast<size_t>(omp_get_thread_num())].get());
      benchmark::DoNotOptimize(r.steps_run);
    }
    wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    trials += batch;
  }
  state.counters["trials_per_second"] = wall_s > 0.0 ? static_cast<double>(trials) / wall_s : 0.0;
}

// What the per-step CPU timing (SPEC §11, simulation.h StepTiming) adds to a
// step: one thread-CPU read and one wall read. Against BM_Trial / steps it
// is the overhead of the timing (the bound: 2% of a trial).
void BM_StepTimingReads(benchmark::State& state) {
  for (auto _ : state) {
    const double cpu = ThreadCpuMicroseconds(), wall = WallMicroseconds();
    benchmark::DoNotOptimize(cpu);
    benchmark::DoNotOptimize(wall);
  }
}

BENCHMARK(BM_StepTimingReads)->Unit(benchmark::kNanosecond);
BENCHMARK(BM_FleetStep)->Arg(6)->Arg(12)->Arg(24)->Arg(48)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Trial)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TrialHorizon)
    ->ArgsProduct({{3, 5, 10, 20}, {0, 1}, {0, 1}})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SweepThroughput)->ArgsProduct({{1, 2}, {0, 1}})->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace usvdmpc::bench

BENCHMARK_MAIN();
