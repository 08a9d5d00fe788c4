#include "usvdmpc/sim/metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>

#include "usvdmpc/model/vessel_id.h"
#include "usvdmpc/net/topology.h"
#include "sim/metrics_internal.h"

namespace usvdmpc {

namespace {

// The links ([sender, receiver], 0-based like a Declaration of events.h)
// each fault corrupts (SPEC §6.3), from the scenario's 1-based fault links
// and agents.
std::vector<std::vector<std::array<int, 2>>> CorruptedLinks(const Scenario& s) {
  const Topology topo = BuildTopology(s.topology, s.num_vessels());
  std::vector<std::vector<std::array<int, 2>>> out;
  for (const FaultConfig& f : s.faults) {
    std::vector<std::array<int, 2>> links;
    if (IsLinkFault(f.type)) {
      links.push_back({VesselIndex(f.link[0]), VesselIndex(f.link[1])});
    } else {
      // A faulty vessel corrupts every link out of it, active or backup.
      const int agent = VesselIndex(f.agent);
      for (int r : topo.receivers[agent]) links.push_back({agent, r});
    }
    out.push_back(std::move(links));
  }
  return out;
}

}  // namespace

PairSeparation ClosestPair(const std::vector<Eigen::Vector2d>& p) {
  PairSeparation best;
  const int n = static_cast<int>(p.size());
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const double d = (p[i] - p[j]).norm();
      // Strictly closer: the first pair in (i, j) order keeps a tie; NaN never wins.
      // The pair is of the metrics document (SPEC §11 `separation.vessels`): 1-based.
      if (d < best.distance) best = {d, VesselId(i), VesselId(j)};
    }
  }
  return best;
}

SeparationMetrics ComputeSeparation(const std::vector<PairSeparation>& per_step,
                                    double safety_distance) {
  SeparationMetrics m;
  for (size_t t = 0; t < per_step.size(); ++t) {
    const PairSeparation& d = per_step[t];
    if (!(d.distance < std::numeric_limits<double>::infinity())) continue;
    if (!m.min_distance || d.distance < *m.min_distance) {
      m.min_distance = d.distance;
      m.step = static_cast<int>(t);
      m.vessels = {d.first, d.second};
    }
    if (d.distance < safety_distance) ++m.steps_below_safety;
  }
  return m;
}

std::optional<int> FirstInBand(const std::vector<double>& e, int from, double tolerance,
                               int hold) {
  const int64_t n = static_cast<int64_t>(e.size());
  // t is in band if e[t .. t+hold-1] (cut at the end) are all within
  // tolerance. One pass: `run` counts the in-band steps ending at u.
  int64_t run = 0;
  for (int64_t u = std::max<int64_t>(from, 0); u < n; ++u) {
    if (!(e[u] <= tolerance)) {
      run = 0;
      continue;
    }
    ++run;
    if (run >= hold) return static_cast<int>(u - run + 1);
  }
  // A run that reaches the last step counts as in band "to the end".
  if (run > 0) return static_cast<int>(n - run);
  return std::nullopt;
}

int TrialMetrics::longest_excursion() const {
  int longest = 0;
  for (const Excursion& x : excursions) {
    if (x.length) longest = std::max(longest, *x.length);
  }
  return longest;
}

bool TrialMetrics::unrecovered() const {
  return std::any_of(excursions.begin(), excursions.end(),
                     [](const Excursion& x) { return !x.length; });
}

namespace {

bool OutOfBand(double e, double tolerance) { return !(e <= tolerance); }

// E as the scores see it: capped at `diverged`, a non-finite E at the cap.
double CappedError(double e, double diverged) {
  return std::isfinite(e) ? std::min(e, diverged) : diverged;
}

// max E over [from, to) (capped), 0 for an empty range.
double CappedPeak(const std::vector<double>& e, int64_t from, int64_t to, double diverged) {
  double peak = 0.0;
  for (int64_t t = std::max<int64_t>(from, 0); t < to; ++t) {
    peak = std::max(peak, CappedError(e[t], diverged));
  }
  return peak;
}

// Excursions after the converged step t_c (SPEC §11).
std::vector<Excursion> FindExcursions(const std::vector<double>& e, int converged,
                                      const SuccessConfig& c) {
  std::vector<Excursion> out;
  const int n = static_cast<int>(e.size());
  int t = converged + 1;
  while (t < n) {
    if (!OutOfBand(e[t], c.tolerance)) {
      ++t;
      continue;
    }
    Excursion x;
    x.start = t;
    const std::optional<int> back = FirstInBand(e, t, c.tolerance, c.hold);
    const int stop = back ? *back : n;
    if (back) x.length = *back - t;
    for (int u = t; u < stop; ++u) x.peak_formation_error = std::max(x.peak_formation_error, e[u]);
    out.push_back(x);
    t = stop;
  }
  return out;
}

}  // namespace

TrialMetrics ComputeTrialMetrics(const Scenario& s,
                                 const std::vector<double>& e,
                                 const std::vector<Declaration>& declarations,
                                 bool diverged) {
  TrialOutcome outcome;
  outcome.formation_error = &e;
  outcome.declarations = &declarations;
  outcome.diverged = diverged;
  return ComputeTrialMetrics(s, outcome);
}

TrialMetrics ComputeTrialMetrics(const Scenario& s, const TrialOutcome& outcome) {
  const std::vector<double>& e = *outcome.formation_error;
  const std::vector<Declaration>& declarations = *outcome.declarations;
  const SuccessConfig& c = s.success;
  TrialMetrics m;
  m.isolated_vessels = outcome.isolated_vessels;
  m.post_verification = FeaturesOf(s.algorithm).post_verification;
  const int n = static_cast<int>(e.size());
  // Divergence is never a number that passes a test: a non-finite E anywhere
  // in the series counts, whatever the caller saw.
  m.diverged = outcome.diverged ||
               std::any_of(e.begin(), e.end(), [](double x) { return !std::isfinite(x); });
  m.final_formation_error = n > 0 ? e.back() : std::numeric_limits<double>::quiet_NaN();
  m.converged_step = FirstInBand(e, 0, c.tolerance, c.hold);
  if (m.converged_step) {
    m.peak_formation_error = *std::max_element(e.begin() + *m.converged_step, e.end());
    m.excursions = FindExcursions(e, *m.converged_step, c);
  }
  double sum_sq = 0.0;
  int count = 0;
  for (int t = c.settle_within; t < n; ++t) {
    sum_sq += e[t] * e[t];
    ++count;
  }
  m.rms_formation_error =
      count > 0 ? std::sqrt(sum_sq / count) : std::numeric_limits<double>::quiet_NaN();

  // Robustness scores (metrics.h): worst over the faults in the run, else
  // the fault-free margin.
  bool any_fault_in_run = false;
  double worst_margin = std::numeric_limits<double>::infinity();
  double worst_stealth = std::numeric_limits<double>::infinity();
  double worst_delay = 0.0;

  const auto corrupted = CorruptedLinks(s);
  std::vector<bool> explained(declarations.size(), false);
  for (size_t fi = 0; fi < s.faults.size(); ++fi) {
    const FaultConfig& f = s.faults[fi];
    FaultMetrics fm;
    if (f.start >= n) {
      // Never injected (a shortened run): neither detected nor missed.
      fm.in_run = false;
      m.faults.push_back(fm);
      continue;
    }
    // A = [start, end) and W = [start, end + recover_within), cut at n.
    const int64_t window_end = std::min<int64_t>(int64_t{f.end} + c.recover_within, n);
    const int64_t late_end = int64_t{f.end} + c.recover_within;  // declarations: any step
    std::optional<int> first_active, first_late;
    for (size_t di = 0; di < declarations.size(); ++di) {
      const Declaration& d = declarations[di];
      if (d.step < f.start || d.step >= late_end) continue;
      const bool on_corrupted =
          std::any_of(corrupted[fi].begin(), corrupted[fi].end(), [&](const auto& l) {
            return l[0] == d.sender && l[1] == d.receiver;
          });
      if (!on_corrupted) continue;
      explained[di] = true;
      std::optional<int>& first = d.step < f.end ? first_active : first_late;
      if (!first || d.step < *first) first = d.step;
    }
    if (first_active) {
      fm.detected = true;
      fm.detection_delay = *first_active - f.start;
    } else if (first_late) {
      fm.detected_late = true;
      fm.late_after_end = *first_late - f.end;
    }
    for (int64_t t = f.start; t < window_end; ++t) {
      fm.peak_formation_error = std::max(fm.peak_formation_error, e[t]);
      if (OutOfBand(e[t], c.tolerance)) {
        ++fm.out_of_band_steps;
        if (!fm.onset) fm.onset = static_cast<int>(t);
      }
    }
    if (!fm.onset) {
      fm.recovery_steps = 0;
    } else if (!OutOfBand(e[window_end - 1], c.tolerance)) {
      // The first step after the last out-of-band step of W.
      int64_t last_out = window_end - 1;
      while (!OutOfBand(e[last_out], c.tolerance)) --last_out;
      fm.recovery_steps = static_cast<int>(last_out + 1 - f.start);
    }
    any_fault_in_run = true;
    const int64_t undetected_until = first_active ? int64_t{*first_active} + 1 : window_end;
    worst_margin =
        std::min(worst_margin, c.tolerance - CappedPeak(e, f.start, window_end, c.diverged));
    worst_stealth = std::min(
        worst_stealth, c.tolerance - CappedPeak(e, f.start, undetected_until, c.diverged));
    worst_delay = std::max(worst_delay, static_cast<double>(first_active
                                                                ? *first_active - f.start
                                                                : window_end - f.start));
    m.faults.push_back(fm);
  }
  if (any_fault_in_run) {
    m.scores.margin = worst_margin;
    m.scores.stealth_margin = worst_stealth;
    m.scores.detection_delay = worst_delay;
  } else if (n > 0) {
    const int from = std::min(c.settle_within, n - 1);
    m.scores.margin = m.scores.stealth_margin = c.tolerance - CappedPeak(e, from, n, c.diverged);
    m.scores.detection_delay = 0.0;
  }
  m.false_alarms = static_cast<int>(std::count(explained.begin(), explained.end(), false));

  if (outcome.separation) m.separation = ComputeSeparation(*outcome.separation, c.safety_distance);

  const bool excursions_ok = !m.unrecovered() && m.longest_excursion() <= c.recover_within;
  const bool collision_ok = !(c.fail_on_collision && m.separation.collision());
  m.success = !m.diverged && n == s.steps && m.converged_step &&
              *m.converged_step <= c.settle_within && excursions_ok &&
              m.final_formation_error <= c.tolerance && outcome.vessels_on_fallback == 0 &&
              collision_ok;
  return m;
}

const char* ToString(ScoreKind score) {
  switch (score) {
    case ScoreKind::kMargin:
      return "margin";
    case ScoreKind::kStealthMargin:
      return "stealth_margin";
    case ScoreKind::kDetectionDelay:
      return "detection_delay";
  }
  return "?";
}

std::optional<ScoreKind> ScoreKindFromString(const std::string& name) {
  for (ScoreKind k : kAllScores) {
    if (name == ToString(k)) return k;
  }
  return std::nullopt;
}

double ScoreOf(const RobustnessScores& scores, ScoreKind score) {
  switch (score) {
    case ScoreKind::kMargin:
      return scores.margin;
    case ScoreKind::kStealthMargin:
      return scores.stealth_margin;
    case ScoreKind::kDetectionDelay:
      return scores.detection_delay;
  }
  return std::numeric_limits<double>::quiet_NaN();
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
