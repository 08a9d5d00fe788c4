// The accumulator's counters come from one table (the USVDMPC_CELL_* lists of
// include/usvdmpc/mc/accumulator.h): Merge, State and FromState are generated
// from it, Add and Statistics are written by hand. These tests check the
// hand-written parts against the table, row by row, so that a counter added
// to the table and forgotten in Add or Statistics fails here.
#include "usvdmpc/mc/accumulator.h"

#include <gtest/gtest.h>

#include <set>
#include <stdexcept>
#include <string>

#include "usvdmpc/mc/statistics.h"

namespace usvdmpc {
namespace {

using nlohmann::json;
using Field = CellAccumulator::StateField;
using Kind = CellAccumulator::FieldKind;

json::json_pointer Pointer(const Field& f) { return json::json_pointer(f.pointer); }

// Trials that between them move every counter: a detected fault and a late
// one, false alarms, isolation, excursions, collisions, network counts, the
// `reference` backend, and an invalid and a failed trial.
CellAccumulator Rich() {
  CellAccumulator a;
  for (int k = 0; k < 2; ++k) {
    TrialRecord r;
    r.trial = k;
    r.status = TrialStatus::kCompleted;
    TrialMetrics& m = r.metrics;
    m.post_verification = true;
    m.success = true;
    m.diverged = true;
    m.false_alarms = 2;
    m.isolated_vessels = 1;
    m.converged_step = 4;
    m.excursions.push_back({10, std::nullopt, 0.3});  // never back: unrecovered
    m.peak_formation_error = 0.4;
    m.final_formation_error = 0.01;
    m.rms_formation_error = 0.1;
    FaultMetrics f;
    f.detected = k == 0;
    f.detection_delay = k == 0 ? std::optional<int>(3) : std::nullopt;
    f.detected_late = k == 1;
    f.late_after_end = k == 1 ? std::optional<int>(2) : std::nullopt;
    f.onset = 18;
    f.recovery_steps = 5;
    f.out_of_band_steps = 7;
    f.peak_formation_error = 0.4;
    m.faults.push_back(f);
    m.separation.min_distance = 0.05;
    m.separation.step = 12;
    m.separation.vessels = {0, 1};
    m.separation.steps_below_safety = 3;
    m.network = NetworkCounts{100, 4, 6, 2};
    for (LayerTotals* t : {&r.upper, &r.lower}) *t = {10, 20, 1, 2, 3, 1};
    a.Add(r);
    LayerSolveRecord upper, lower;
    upper.solve_us = {120.0, 80.0};
    lower.solve_us = {40.0};
    StepTiming steps;
    steps.cpu_us = {100.0};
    steps.preempted_us = {2.5};
    steps.cpu_us_total = 300.0;
    steps.wall_us_total = 310.0;
    a.AddTiming({&upper, &lower, &steps});
  }
  TrialRecord invalid;
  invalid.trial = 2;
  invalid.status = TrialStatus::kInvalid;
  invalid.error = "drawn scenario invalid";
  a.Add(invalid);
  TrialRecord failed = invalid;
  failed.trial = 3;
  failed.status = TrialStatus::kFailed;
  a.Add(failed);
  return a;
}

// The rich state with every field set to a value of its own, from `base` on:
// counts base + i, histograms one sample of base + i, sums base + i units.
json Distinct(long long base) {
  json state = Rich().State();
  long long i = base;
  for (const Field& f : CellAccumulator::StateFields()) {
    json& x = state[Pointer(f)];
    ++i;
    switch (f.kind) {
      case Kind::kCount:
        x = i;
        break;
      case Kind::kStepHistogram:
        x = {{"count", 1}, {"sum", i}, {"min", i}, {"max", i}, {"buckets", {{i, 1}}}};
        break;
      case Kind::kLogHistogram:
        x = {{"scale", x["scale"]},
             {"count", 1},
             {"sum", std::to_string(i)},
             {"min", static_cast<double>(i)},
             {"max", static_cast<double>(i)},
             {"buckets", {{i, 1}}}};
        break;
      case Kind::kSum:
        x = std::to_string(i);
        break;
    }
  }
  return state;
}

TEST(AccumulatorTableTest, EveryRowHasItsOwnPlaceInTheState) {
  const std::vector<Field> fields = CellAccumulator::StateFields();
  std::set<std::string> seen;
  for (const Field& f : fields) EXPECT_TRUE(seen.insert(f.pointer).second) << f.pointer;
  const json state = Rich().State();
  for (const Field& f : fields) EXPECT_TRUE(state.contains(Pointer(f))) << f.pointer;
  // The table is the counters': the 25 counts, 7 step and 7 log histograms,
  // 2 sums, and 6 totals and a solve-time histogram per layer.
  EXPECT_EQ(fields.size(), 25u + 7 + 7 + 2 + 2 * 7);
}

// A row added to the table but not to Add stays 0 here.
TEST(AccumulatorTableTest, AddMovesEveryCounter) {
  const json state = Rich().State();
  for (const Field& f : CellAccumulator::StateFields()) {
    const json& x = state[Pointer(f)];
    switch (f.kind) {
      case Kind::kCount:
        EXPECT_GT(x.get<long long>(), 0) << f.pointer;
        break;
      case Kind::kStepHistogram:
      case Kind::kLogHistogram:
        EXPECT_GT(x["count"].get<long long>(), 0) << f.pointer;
        break;
      case Kind::kSum:
        EXPECT_NE(x.get<std::string>(), "0") << f.pointer;
        break;
    }
  }
}

// Every field restored into its own member and written back from it.
TEST(AccumulatorTableTest, StateRoundTripsEveryFieldWithItsOwnValue) {
  const json state = Distinct(1000);
  EXPECT_EQ(CellAccumulator::FromState(state, "s.json", "cells[0].state").State(), state);
}

TEST(AccumulatorTableTest, MergeAddsEveryField) {
  // Bucket indices stay below the µs scale's ~2,780 buckets.
  const json a = Distinct(1000), b = Distinct(2000);
  CellAccumulator merged = CellAccumulator::FromState(a, "a.json", "state");
  merged.Merge(CellAccumulator::FromState(b, "b.json", "state"));
  const json m = merged.State();
  for (const Field& f : CellAccumulator::StateFields()) {
    const auto p = Pointer(f);
    switch (f.kind) {
      case Kind::kCount:
        EXPECT_EQ(m[p], a[p].get<long long>() + b[p].get<long long>()) << f.pointer;
        break;
      case Kind::kStepHistogram:
        EXPECT_EQ(m[p]["count"], 2) << f.pointer;
        EXPECT_EQ(m[p]["sum"], a[p]["sum"].get<long long>() + b[p]["sum"].get<long long>())
            << f.pointer;
        break;
      case Kind::kLogHistogram:
        EXPECT_EQ(m[p]["count"], 2) << f.pointer;
        EXPECT_EQ(m[p]["sum"], std::to_string(std::stoll(a[p]["sum"].get<std::string>()) +
                                              std::stoll(b[p]["sum"].get<std::string>())))
            << f.pointer;
        break;
      case Kind::kSum:
        EXPECT_EQ(m[p], std::to_string(std::stoll(a[p].get<std::string>()) +
                                       std::stoll(b[p].get<std::string>())))
            << f.pointer;
        break;
    }
  }
}

// A row added to the table but not reported by Statistics shows here: one
// more of any field changes the cell's statistics. converged_trials alone is
// kept for the state only (converged_step's histogram counts the same trials).
TEST(AccumulatorTableTest, EveryFieldReachesTheStatistics) {
  const json state = Distinct(1000);
  // As text: the distinct counts make rates above 1, whose intervals are NaN
  // (null in the text), and NaN compares unequal to itself.
  const std::string statistics =
      CellAccumulator::FromState(state, "s.json", "state").Statistics().dump();
  for (const Field& f : CellAccumulator::StateFields()) {
    if (f.pointer == "/counts/converged_trials") continue;
    json changed = state;
    json& x = changed[Pointer(f)];
    switch (f.kind) {
      case Kind::kCount:
        x = x.get<long long>() + 1;
        break;
      case Kind::kStepHistogram:
        x["sum"] = x["sum"].get<long long>() + 1;
        x["max"] = x["sum"];
        x["min"] = x["sum"];
        x["buckets"] = {{x["sum"], 1}};
        break;
      case Kind::kLogHistogram:
        x["sum"] = std::to_string(std::stoll(x["sum"].get<std::string>()) * 2);
        x["max"] = x["max"].get<double>() * 2;
        x["min"] = x["min"].get<double>() * 2;
        break;
      case Kind::kSum:
        x = std::to_string(std::stoll(x.get<std::string>()) * 1000);
        break;
    }
    EXPECT_NE(CellAccumulator::FromState(changed, "s.json", "state").Statistics().dump(), statistics)
        << f.pointer;

  }
}

TEST(AccumulatorOptionsTest, ErrorsKeptIsValidatedAndKeepsTheLowestTrials) {
  for (long long bad : {-1LL, CellAccumulatorOptions::kMaxErrorsKept + 1}) {
    CellAccumulatorOptions options;
    options.errors_kept = bad;
    try {
      CellAccumulator a(options);
      FAIL() << "errors_kept " << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("errors_kept"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("[0, 1000]"), std::string::npos) << e.what();
    }
  }
  CellAccumulatorOptions options;
  options.errors_kept = 2;
  CellAccumulator a(options);
  for (long long k : {7, 3, 5, 1}) {
    TrialRecord r;
    r.trial = k;
    r.status = TrialStatus::kFailed;
    r.error = "boom";
    a.Add(r);
  }
  const json errors = a.Statistics()["errors"];
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0]["trial"], 1);
  EXPECT_EQ(errors[1]["trial"], 3);
  EXPECT_EQ(a.trials_seen(), 4);
}

TEST(AccumulatorOptionsTest, HistogramScalesAndSumUnitsAreValidated) {
  const auto message = [](const LogScale& s) {
    try {
      LogHistogram h(s);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message({0.0, 1e9, 1.01, 1e-3}).find("LogScale.min"), std::string::npos);
  EXPECT_NE(message({2e9, 1e9, 1.01, 1e-3}).find("LogScale.min"), std::string::npos);
  EXPECT_NE(message({1e-3, INFINITY, 1.01, 1e-3}).find("LogScale.max"), std::string::npos);
  EXPECT_NE(message({1e-3, 1e9, 1.0, 1e-3}).find("LogScale.ratio"), std::string::npos);
  EXPECT_NE(message({1e-3, 1e9, 1.0000001, 1e-3}).find("LogScale.ratio"), std::string::npos);
  EXPECT_NE(message({1e-3, 1e9, 1.01, 0.0}).find("LogScale.sum_unit"), std::string::npos);
  EXPECT_EQ(message(kLengthScale), "accepted");
  EXPECT_EQ(message(kMicrosecondScale), "accepted");
  EXPECT_THROW(FixedPointSum(0.0), std::invalid_argument);
  EXPECT_THROW(FixedPointSum(std::nan("")), std::invalid_argument);
}

}  // namespace
}  // namespace usvdmpc
