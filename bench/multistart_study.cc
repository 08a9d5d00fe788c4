// Multi-start study of the upper layer (issue 12: local minima at long
// horizons). Not a benchmark and not a test: a one-off measurement, run by
// hand (bench/README.md, "Multi-start on the upper layer").
//
// For each horizon pair (N_p, N_c) it records one trial of the paper fault
// scenario (every upper problem F_i of every vessel and step, as the closed
// loop handed it to its solver) and solves each problem from
//   (a) the closed-loop warm start (the shifted previous solution),
//   (b) a cold start: every input = v_des,
//   (c) K random starts, uniform in the input box, from a counter-based
//       stream keyed by (seed, instance, start): reproducible,
// with the reference solver, then again with Ceres (UpperLayerSolver) from
// the same starts. Every cost is UpperCost of the final inputs (one
// definition for both solvers). An instance "improves" when the best of
// (b)-(c) is below the warm start's cost by more than 1e-6 (1 + cost).
//
// Usage: usvdmpc_multistart_study [K=8] [seed=1]
#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include "support/bench_instances.h"
#include "usvdmpc/layers/reference_solver.h"
#include "usvdmpc/base/rng.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/layers/upper_layer.h"

namespace usvdmpc {
namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The starts of one instance: warm, cold, then K random.
std::vector<std::vector<Eigen::Vector3d>> Starts(const UpperLayerOptions& o,
                                                 const UpperLayerProblem& p,
                                                 int k_random,
                                                 uint64_t seed,
                                                 uint64_t instance) {
  std::vector<std::vector<Eigen::Vector3d>> starts;
  starts.push_back(p.warm_start);
  starts.emplace_back(o.nc, p.v_des);
  for (int s = 0; s < k_random; ++s) {
    Rng rng(seed, instance, StreamKind::kDraws, static_cast<uint64_t>(s));
    std::vector<Eigen::Vector3d> u(o.nc);
    for (auto& v : u) {
      for (int a = 0; a < 3; ++a) v[a] = rng.Uniform(o.input_min[a], o.input_max[a]);
    }
    starts.push_back(std::move(u));
  }
  return starts;
}

struct SolverRun {
  std::vector<double> cost;  // per start
  std::vector<double> us;    // per start
};

template <typename Solver>
SolverRun SolveAll(Solver* solver,
                   const UpperLayerOptions& o,
                   UpperLayerProblem p,
                   const std::vector<std::vector<Eigen::Vector3d>>& starts) {
  SolverRun run;
  UpperLayerSolution s;
  for (const auto& start : starts) {
    p.warm_start = start;
    const auto t0 = std::chrono::steady_clock::now();
    solver->Solve(p, &s);
    const auto t1 = std::chrono::steady_clock::now();
    run.us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    run.cost.push_back(UpperCost(o, p, s.inputs));
  }
  return run;
}

struct Tally {
  int instances = 0;
  int improved = 0;       // some start beats the warm start
  int improved_cold = 0;  // the cold start alone beats it
  std::vector<double> gains;      // absolute, improved instances
  std::vector<double> rel_gains;  // relative to the warm cost
  double warm_us = 0.0, all_us = 0.0;
};

bool Beats(double candidate, double warm) { return candidate < warm - 1e-6 * (1.0 + warm); }

void Accumulate(const SolverRun& run, Tally* t) {
  const double warm = run.cost[0];
  const double best = *std::min_element(run.cost.begin() + 1, run.cost.end());
  ++t->instances;
  if (Beats(best, warm)) {
    ++t->improved;
    t->gains.push_back(warm - best);
    t->rel_gains.push_back((warm - best) / warm);
  }
  if (Beats(run.cost[1], warm)) ++t->improved_cold;
  t->warm_us += run.us[0];
  for (double us : run.us) t->all_us += us;
}

void Print(const char* solver, int np, int nc, const Tally& t) {
  double max_gain = 0.0, max_rel = 0.0;
  for (double g : t.gains) max_gain = std::max(max_gain, g);
  for (double g : t.rel_gains) max_rel = std::max(max_rel, g);
  std::printf(
      "%-9s np=%2d nc=%2d  instances=%4d  improved=%3d (%.1f%%)  by cold=%3d  "
      "gain max=%.4g median=%.4g  rel max=%.3g median=%.3g  time all/warm=%.2f "
      "(warm mean %.0f us)\n",
      solver, np, nc, t.instances, t.improved, 100.0 * t.improved / t.instances,
      t.improved_cold, max_gain, Median(t.gains), max_rel, Median(t.rel_gains),
      t.all_us / t.warm_us, t.warm_us / t.instances);
}

int Main(int argc, char** argv) {
  const int k_random = argc > 1 ? std::atoi(argv[1]) : 8;
  const uint64_t seed = argc > 2 ? std::strtoull(argv[2], nullptr, 10) : 1;
  const Scenario base = LoadScenario(USVDMPC_BENCH_SCENARIO);
  const std::vector<std::pair<int, int>> horizons = {{5, 4}, {10, 9}, {10, 4}, {20, 19}, {20, 4}};
  std::printf("K=%d random starts + cold, seed %llu, scenario %s\n", k_random,
              static_cast<unsigned long long>(seed), USVDMPC_BENCH_SCENARIO);
  for (const auto& [np, nc] : horizons) {
    Scenario s = base;
    s.horizon.np = np;
    s.horizon.nc = nc;
    s.lower.np.reset();
    s.lower.nc.reset();
    const RecordedProblems r = RecordProblems(s, 0);
    UpperLayerOptions o = r.upper_options;
    o.solver = SolverBackend::kCeres;
    UpperReferenceSolver reference(o);
    UpperLayerSolver ceres(o);
    Tally tr, tc;
    int confirmed = 0, ref_improved = 0;
    double worst_disagree = 0.0;
    for (size_t i = 0; i < r.upper.size(); ++i) {
      const UpperLayerProblem& p = r.upper[i];
      const auto starts = Starts(o, p, k_random, seed, i);
      const SolverRun rr = SolveAll(&reference, o, p, starts);
      const SolverRun rc = SolveAll(&ceres, o, p, starts);
      Accumulate(rr, &tr);
      Accumulate(rc, &tc);
      worst_disagree = std::max(worst_disagree, std::abs(rr.cost[0] - rc.cost[0]) /
                                                    (1.0 + rr.cost[0]));
      const double best_ceres = *std::min_element(rc.cost.begin() + 1, rc.cost.end());
      if (Beats(best_ceres, rc.cost[0])) {
        std::printf("  np=%d nc=%d instance %zu (step %zu vessel %zu): ceres warm %.6g  "
                    "ceres best %.6g\n",
                    np, nc, i, i / r.num_vessels, i % r.num_vessels, rc.cost[0], best_ceres);
      }
      const double best = *std::min_element(rr.cost.begin() + 1, rr.cost.end());
      if (Beats(best, rr.cost[0])) {
        ++ref_improved;
        // Confirmed: Ceres from the reference's winning start also beats
        // Ceres from the warm start.
        const size_t w = std::min_element(rr.cost.begin() + 1, rr.cost.end()) - rr.cost.begin();
        if (Beats(rc.cost[w], rc.cost[0])) ++confirmed;
        std::printf("  np=%d nc=%d instance %zu (step %zu vessel %zu): reference warm %.6g  best %.6g "
                    "(start %zu)  ceres warm %.6g  ceres same start %.6g\n",
                    np, nc, i, i / r.num_vessels, i % r.num_vessels, rr.cost[0], best, w,
                    rc.cost[0], rc.cost[w]);
      }
    }
    Print("reference", np, nc, tr);
    Print("ceres", np, nc, tc);
    std::printf("  confirmed by ceres: %d of %d; warm-start ref vs ceres max rel diff %.3g\n",
                confirmed, ref_improved, worst_disagree);
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace
}  // namespace usvdmpc

int main(int argc, char** argv) { return usvdmpc::Main(argc, argv); }
