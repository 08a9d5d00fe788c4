#include "support/bench_instances.h"

#include <algorithm>
#include <functional>
#include <stdexcept>
#include <utility>

#include "usvdmpc/base/geometry.h"
#include "usvdmpc/base/rng.h"
#include "usvdmpc/sim/simulation.h"
#include "support/function_hooks.h"

namespace usvdmpc {

int BenchControlHorizon(int np) { return std::clamp(np - 1, 1, 20); }

RecordedProblems RecordProblems(const Scenario& scenario, int np) {
  Scenario s = scenario;
  if (np > 0) {
    s.horizon.np = np;
    s.horizon.nc = BenchControlHorizon(np);
    s.lower.np.reset();
    s.lower.nc.reset();
  }
  RecordedProblems out;
  out.upper_options = UpperOptionsFor(s);
  out.model = MakeVesselModel(s.vessel);
  out.lower_options = LowerOptionsFor(s, out.model);
  out.num_vessels = s.num_vessels();
  for (const auto& o : s.offsets) {
    out.slot_world.push_back(Rotation2(s.reference.heading) * Eigen::Vector2d(o[0], o[1]));
  }
  out.upper.resize(static_cast<size_t>(s.steps) * out.num_vessels);
  FunctionHooks record;
  record.upper = [&](int vessel, int step, const UpperLayerProblem& p) {
    out.upper[static_cast<size_t>(step) * out.num_vessels + vessel] = p;
  };
  record.lower = [&](int, int, const LowerLayerProblem& p) { out.lower.push_back(p); };
  TrialOptions options;
  options.record_trace = false;
  options.hooks = &record;
  TrialWorkspace workspace;
  const TrialResult result = RunTrial(s, options, &workspace);
  out.steps = result.steps_run;
  out.upper.resize(static_cast<size_t>(out.steps) * out.num_vessels);
  return out;
}

std::vector<UpperLayerProblem> UpperBenchInstances(const RecordedProblems& r,
                                                   int neighbours,
                                                   uint64_t seed) {
  if (neighbours < 0 || neighbours > r.num_vessels - 1) {
    throw std::invalid_argument("UpperBenchInstances: neighbours must be in 0..N-1");
  }
  std::vector<UpperLayerProblem> out;
  for (int t = 0; t < r.steps; ++t) {
    for (int i = 1; i < r.num_vessels; ++i) {
      UpperLayerProblem p = r.upper[static_cast<size_t>(t) * r.num_vessels + i];
      Rng rng(seed, static_cast<uint64_t>(t), StreamKind::kDraws, static_cast<uint64_t>(i));
      // Too many: drop random ones (Fisher-Yates prefix, order kept).
      while (static_cast<int>(p.neighbours.size()) > neighbours) {
        const int last = static_cast<int>(p.neighbours.size()) - 1;
        p.neighbours.erase(p.neighbours.begin() + rng.UniformInt(0, last));
      }
      // Too few: senders the vessel does not listen to, in random order.
      // A received trajectory is the sender's assumed trajectory z^a(.|t)
      // (SPEC §7.3), which is its own problem's z_assumed at this step.
      std::vector<int> others;
      for (int j = 0; j < r.num_vessels; ++j) {
        if (j == i) continue;
        const Eigen::Vector2d offset = r.slot_world[i] - r.slot_world[j];
        const bool listened =
            std::any_of(p.neighbours.begin(), p.neighbours.end(), [&](const UpperNeighbour& nb) {
              return (nb.offset_difference - offset).norm() < 1e-12;
            });
        if (!listened) others.push_back(j);
      }
      for (int a = static_cast<int>(others.size()) - 1; a > 0; --a) {
        std::swap(others[a], others[rng.UniformInt(0, a)]);
      }
      for (int j : others) {
        if (static_cast<int>(p.neighbours.size()) >= neighbours) break;
        const UpperLayerProblem& pj = r.upper[static_cast<size_t>(t) * r.num_vessels + j];
        UpperNeighbour nb;
        if (pj.use_assumed) {
          nb.trajectory = pj.z_assumed;
        } else {
          UpperRollout(r.upper_options, pj.z0, pj.d_hat, pj.warm_start, &nb.trajectory);
        }
        nb.offset_difference = r.slot_world[i] - r.slot_world[j];
        p.neighbours.push_back(std::move(nb));
      }
      out.push_back(std::move(p));
    }
  }
  return out;
}

}  // namespace usvdmpc
