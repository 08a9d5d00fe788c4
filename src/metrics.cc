#include "usvdmpc/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "usvdmpc/topology.h"

namespace usvdmpc {

std::vector<std::vector<std::array<int, 2>>> CorruptedLinks(const Scenario& s) {
  const Topology topo = BuildTopology(s.topology, s.num_vessels());
  std::vector<std::vector<std::array<int, 2>>> out;
  for (const FaultConfig& f : s.faults) {
    std::vector<std::array<int, 2>> links;
    if (IsLinkFault(f.type)) {
      links.push_back(f.link);
    } else {
      // A faulty vessel corrupts every link out of it, active or backup.
      for (int r : topo.receivers[f.agent - 1]) links.push_back({f.agent, r + 1});
    }
    out.push_back(std::move(links));
  }
  return out;
}

std::optional<int> FirstInBand(const std::vector<double>& e, int from, double tolerance,
                               int hold) {
  const int n = static_cast<int>(e.size());
  // Forward scan: t is in band if e[t..t+hold-1] (clipped at the end) are all
  // within tolerance.
  for (int t = std::max(from, 0); t < n; ++t) {
    const int last = std::min(n, t + hold);
    bool ok = true;
    for (int u = t; u < last && ok; ++u) ok = e[u] <= tolerance;
    if (ok) return t;
  }
  return std::nullopt;
}

TrialMetrics ComputeTrialMetrics(const Scenario& s,
                                 const std::vector<double>& e,
                                 const std::vector<Declaration>& declarations,
                                 bool diverged) {
  const SuccessConfig& c = s.success;
  TrialMetrics m;
  m.diverged = diverged;
  m.post_verification = FeaturesOf(s.algorithm).post_verification;
  const int n = static_cast<int>(e.size());
  m.final_formation_error = n > 0 ? e.back() : std::numeric_limits<double>::quiet_NaN();
  m.converged_step = FirstInBand(e, 0, c.tolerance, c.hold);
  if (m.converged_step) {
    m.peak_formation_error = *std::max_element(e.begin() + *m.converged_step, e.end());
  }
  double sum_sq = 0.0;
  int count = 0;
  for (int t = c.settle_within; t < n; ++t) {
    sum_sq += e[t] * e[t];
    ++count;
  }
  m.rms_formation_error =
      count > 0 ? std::sqrt(sum_sq / count) : std::numeric_limits<double>::quiet_NaN();

  const auto corrupted = CorruptedLinks(s);
  std::vector<bool> explained(declarations.size(), false);
  bool all_recovered = true;
  for (size_t fi = 0; fi < s.faults.size(); ++fi) {
    const FaultConfig& f = s.faults[fi];
    const int window_end = f.end + c.recover_within;  // exclusive
    FaultMetrics fm;
    if (f.start >= n) {
      // Never injected (a shortened run): neither detected nor missed.
      fm.in_run = false;
      m.faults.push_back(fm);
      continue;
    }
    for (size_t di = 0; di < declarations.size(); ++di) {
      const Declaration& d = declarations[di];
      if (d.step < f.start || d.step >= window_end) continue;
      const bool on_corrupted =
          std::any_of(corrupted[fi].begin(), corrupted[fi].end(), [&](const auto& l) {
            return l[0] == d.sender && l[1] == d.receiver;
          });
      if (!on_corrupted) continue;
      explained[di] = true;
      if (!fm.detected) {
        fm.detected = true;
        fm.detection_delay = d.step - f.start;
      }
    }
    if (const auto back = FirstInBand(e, f.start, c.tolerance, c.hold)) {
      fm.recovery_steps = *back - f.start;
    }
    for (int t = std::max(f.start, 0); t < std::min(window_end, n); ++t) {
      fm.peak_formation_error = std::max(fm.peak_formation_error, e[t]);
    }
    if (!fm.recovery_steps || *fm.recovery_steps > c.recover_within) {
      all_recovered = false;
    }
    m.faults.push_back(fm);
  }
  m.false_alarms = static_cast<int>(std::count(explained.begin(), explained.end(), false));

  m.success = !diverged && n == s.steps && m.converged_step &&
              *m.converged_step <= c.settle_within && all_recovered &&
              m.final_formation_error <= c.tolerance;
  return m;
}

namespace {

double SortedPercentile(const std::vector<double>& sorted, double q) {
  const double pos = q * static_cast<double>(sorted.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (pos - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
}

}  // namespace

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  return SortedPercentile(v, q);
}

SampleSummary Summarize(const std::vector<double>& v) {
  SampleSummary s;
  s.count = static_cast<long long>(v.size());
  if (v.empty()) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    s.mean = s.p50 = s.p95 = s.p99 = s.max = nan;
    return s;
  }
  std::vector<double> sorted = v;
  std::sort(sorted.begin(), sorted.end());
  auto at = [&](double q) { return SortedPercentile(sorted, q); };
  s.mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  s.p50 = at(0.5);
  s.p95 = at(0.95);
  s.p99 = at(0.99);
  s.max = sorted.back();
  return s;
}

}  // namespace usvdmpc
