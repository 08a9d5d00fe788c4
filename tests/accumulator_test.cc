// The per-cell accumulators a sweep's statistics come from: exact merges in
// any order, a state that round-trips, and the statistics they give on
// hand-made trial records.
#include "usvdmpc/mc/accumulator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/mc/statistics.h"

namespace usvdmpc {
namespace {

using nlohmann::json;

// A completed trial: success or not, one fault detected (delay) or late, a
// peak error, `false_alarms`.
TrialRecord Trial(long long k, bool success, std::optional<int> delay, bool late, double peak,
                  int false_alarms = 0) {
  TrialRecord r;
  r.trial = k;
  r.status = TrialStatus::kCompleted;
  TrialMetrics& m = r.metrics;
  m.post_verification = true;
  m.success = success;
  m.converged_step = 4;
  m.peak_formation_error = peak;
  m.final_formation_error = peak / 10;
  m.rms_formation_error = peak / 5;
  m.false_alarms = false_alarms;
  FaultMetrics f;
  f.detected = delay.has_value();
  f.detection_delay = delay;
  f.detected_late = !delay && late;
  if (f.detected_late) f.late_after_end = 0;
  f.onset = 18;
  f.recovery_steps = 3;
  f.out_of_band_steps = 2;
  f.peak_formation_error = peak;
  m.faults.push_back(f);
  r.upper.solves = 300;
  r.upper.iterations = 600;
  r.lower.solves = 300;
  r.lower.iterations = 1200;
  return r;
}

TEST(AccumulatorTest, StatisticsOfHandMadeTrials) {
  CellAccumulator a;
  a.Add(Trial(0, true, 0, false, 0.05));
  a.Add(Trial(1, true, 2, false, 0.07));
  a.Add(Trial(2, false, std::nullopt, true, 0.9, 1));
  a.Add(Trial(3, false, std::nullopt, false, 2.0, 2));
  TrialRecord invalid;
  invalid.trial = 4;
  invalid.status = TrialStatus::kInvalid;
  invalid.error = "faults[0].end: must be after start";
  a.Add(invalid);
  const json s = a.Statistics();
  EXPECT_EQ(s["trials"], 4);  // the rates' denominator: completed trials
  EXPECT_EQ(s["invalid_trials"], 1);
  EXPECT_EQ(s["success"]["count"], 2);
  EXPECT_DOUBLE_EQ(s["success"]["rate"].get<double>(), 0.5);
  const auto ci = WilsonInterval(2, 4);
  EXPECT_DOUBLE_EQ(s["success"]["ci95"][0].get<double>(), ci[0]);
  const json& d = s["detection"];
  EXPECT_EQ(d["faults"], 4);
  EXPECT_EQ(d["detected"], 2);
  EXPECT_DOUBLE_EQ(d["rate"].get<double>(), 0.5);
  EXPECT_EQ(d["late"]["count"], 1);  // apart from the detections
  EXPECT_DOUBLE_EQ(d["late"]["rate"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(d["delay_steps"]["mean"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(d["delay_steps"]["p50"].get<double>(), 1.0);  // exact for steps
  EXPECT_EQ(d["delay_steps"]["max"], 2);
  EXPECT_EQ(d["false_alarm_trials"], 2);
  EXPECT_EQ(d["false_alarms"], 3);
  EXPECT_EQ(s["errors"][0]["trial"], 4);
  // Errors as percentiles from the log histogram: within 0.5%.
  EXPECT_NEAR(s["formation_error"]["peak"]["p50"].get<double>(), 0.485, 0.005 * 0.485);
  EXPECT_EQ(s["formation_error"]["peak"]["max"], 2.0);
  EXPECT_NEAR(s["formation_error"]["peak"]["mean"].get<double>(), (0.05 + 0.07 + 0.9 + 2.0) / 4,
              1e-12);
  EXPECT_DOUBLE_EQ(s["solver"]["lower"]["mean_iterations"].get<double>(), 4.0);
}

TEST(AccumulatorTest, NothingIsARateWithoutPostVerification) {
  CellAccumulator a;
  TrialRecord r = Trial(0, true, std::nullopt, false, 0.1);
  r.metrics.post_verification = false;
  a.Add(r);
  const json s = a.Statistics();
  EXPECT_TRUE(s["detection"]["rate"].is_null());
  EXPECT_TRUE(s["detection"]["late"]["rate"].is_null());
  EXPECT_TRUE(s["detection"]["false_alarm_rate"].is_null());
  EXPECT_EQ(s["detection"]["faults"], 1);
}

// Random records added in one accumulator, or spread over three and merged
// in two orders, or sent through State/FromState: the same state exactly.
TEST(AccumulatorTest, MergesAreExactAndOrderFreeAndStatesRoundTrip) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> error(1e-9, 3.0);
  std::uniform_int_distribution<int> delay(0, 12);
  std::bernoulli_distribution coin(0.5);
  CellAccumulator all, parts[3];
  std::vector<double> solve_us;
  for (int k = 0; k < 300; ++k) {
    const TrialRecord r =
        Trial(k, coin(rng), coin(rng) ? std::optional<int>(delay(rng)) : std::nullopt, coin(rng),
              error(rng), coin(rng) ? 1 : 0);
    LayerSolveRecord upper, lower;
    for (int i = 0; i < 5; ++i) {
      upper.solve_us.push_back(std::exp(error(rng) * 3));
      lower.solve_us.push_back(std::exp(error(rng) * 4));
    }
    StepTiming steps;
    steps.cpu_us = {100.0 + k, 120.5};
    steps.preempted_us = {0.0, 3.25};
    steps.cpu_us_total = 220.5 + k;
    steps.wall_us_total = 224.0 + k;
    const TrialTiming timing{&upper, &lower, &steps};
    all.Add(r);
    all.AddTiming(timing);
    parts[k % 3].Add(r);
    parts[k % 3].AddTiming(timing);
  }
  CellAccumulator forward = parts[0], backward = parts[2];
  forward.Merge(parts[1]);
  forward.Merge(parts[2]);
  backward.Merge(parts[1]);
  backward.Merge(parts[0]);
  EXPECT_EQ(forward.State(), all.State());
  EXPECT_EQ(backward.State(), all.State());
  EXPECT_EQ(forward.Statistics(), all.Statistics());
  const CellAccumulator restored = CellAccumulator::FromState(all.State(), "s.json", "cells[0].state");
  EXPECT_EQ(restored.State(), all.State());
  EXPECT_EQ(restored.Statistics(), all.Statistics());
}

TEST(AccumulatorTest, AMalformedStateNamesItsPath) {
  CellAccumulator a;
  a.Add(Trial(0, true, 1, false, 0.5));
  json state = a.State();
  state["steps"]["detection_delay"]["count"] = 7;  // does not match its buckets
  try {
    CellAccumulator::FromState(state, "s.json", "cells[3].state");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "s.json");
    EXPECT_EQ(e.json_path(), "cells[3].state.steps.detection_delay");
  }
  state = a.State();
  state["formation_error"]["peak"]["scale"][2] = 1.02;
  EXPECT_THROW(CellAccumulator::FromState(state, "s.json", "x"), InputError);
  state = a.State();
  state["counts"].erase("detected");
  EXPECT_THROW(CellAccumulator::FromState(state, "s.json", "x"), InputError);
}

TEST(FixedPointSumTest, OrderDoesNotChangeTheSum) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> x(0.0, 1e6);
  std::vector<double> v(2000);
  for (double& e : v) e = x(rng);
  FixedPointSum a(1e-3), b(1e-3);
  for (double e : v) a.Add(e);
  for (auto it = v.rbegin(); it != v.rend(); ++it) b.Add(*it);
  EXPECT_TRUE(a == b);
  FixedPointSum c(1e-3);
  ASSERT_TRUE(c.FromString(a.ToString()));
  EXPECT_TRUE(c == a);
  EXPECT_FALSE(c.FromString("-5"));
  EXPECT_FALSE(c.FromString("12a"));
}

TEST(LengthHistogramTest, HoldsThePapersErrorsAndHasZeroAndOverflowBuckets) {
  LogHistogram h(kLengthScale);
  for (double e : {3.7e-8, 5.1e-8, 2.0e-12, 0.0, 1e-16, 2e9}) h.Add(e);
  h.Add(std::nan(""));  // not a sample
  EXPECT_EQ(h.count(), 6);
  EXPECT_EQ(h.min(), 0.0);
  EXPECT_EQ(h.max(), 2e9);
  EXPECT_EQ(h.first(), 0);  // the zero bucket holds 0 and 1e-16
  EXPECT_EQ(h.counts()[0], 2u);
  EXPECT_EQ(h.counts().back(), 1u);  // the overflow bucket holds 2e9
  EXPECT_EQ(h.first() + static_cast<int>(h.counts().size()), h.bucket_count());
  // The order statistics 1e-16 < 2e-12 < 3.7e-8: the median of six lies
  // between 2e-12 and 3.7e-8, each to 0.5%.
  EXPECT_NEAR(h.Percentile(0.4), 2.0e-12, 0.005 * 2.0e-12);
  EXPECT_NEAR(h.Percentile(0.6), 3.7e-8, 0.005 * 3.7e-8);
  EXPECT_EQ(h.Percentile(1.0), 2e9);
}

TEST(IntHistogramTest, PercentilesAreExactAndOverflowCounts) {
  IntHistogram h;
  for (long long v : {0, 3, 3, 7, 10}) h.Add(v);
  EXPECT_DOUBLE_EQ(h.Percentile(0.5), 3.0);
  EXPECT_DOUBLE_EQ(h.Percentile(0.9), 8.8);  // 7 + 0.6 * (10 - 7)
  EXPECT_DOUBLE_EQ(h.mean(), 4.6);
  h.Add(IntHistogram::kLimit + 5);
  EXPECT_EQ(h.max(), IntHistogram::kLimit + 5);
  EXPECT_EQ(h.Buckets().back()[0], IntHistogram::kLimit);
  IntHistogram r;
  ASSERT_TRUE(r.Restore(h.Buckets(), h.sum(), h.min(), h.max()));
  EXPECT_EQ(r.Buckets(), h.Buckets());
  EXPECT_DOUBLE_EQ(r.Percentile(0.5), h.Percentile(0.5));
}

}  // namespace
}  // namespace usvdmpc
