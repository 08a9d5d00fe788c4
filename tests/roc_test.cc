// ROC curves of a summary (SPEC §13) on hand-made cells: one curve per
// detector, false alarms from the fault-free twins, the trapezoid area and
// the operating points.
#include <gtest/gtest.h>

#include "usvdmpc/mc/summary.h"

namespace usvdmpc {
namespace {

using nlohmann::json;

// A cell with `detected` of 100 faults detected (or a fault-free one) and
// `false_alarm_trials` of 100 trials with a false alarm.
json Cell(const std::string& detector, const std::string& key, double threshold, bool faulty,
          long long detected, long long false_alarm_trials) {
  json params = {{"pv.detector", detector}, {key, threshold},
                 {"faults", faulty ? json::array({json{{"type", "ramp"}}}) : json::array()}};
  const auto rate = [](long long x) { return json(static_cast<double>(x) / 100.0); };
  return {{"params", params},
          {"detector", detector},
          {"faults_per_trial", faulty ? 1 : 0},
          {"trials", 100},
          {"detection",
           {{"faults", faulty ? 100 : 0},
            {"detected", faulty ? json(detected) : json(0)},
            {"rate", faulty ? rate(detected) : json(nullptr)},
            {"ci95", json::array({0.0, 1.0})},
            {"late", {{"count", 0}, {"rate", 0.0}, {"ci95", json::array({0.0, 0.1})}}},
            {"delay_steps", {{"mean", 2.0}, {"p50", 2.0}, {"p95", 4.0}, {"max", 5}}},
            {"false_alarm_trials", false_alarm_trials},
            {"false_alarm_rate", rate(false_alarm_trials)},
            {"false_alarm_ci95", json::array({0.0, 0.1})}}}};
}

TEST(RocTest, OneCurvePerDetectorWithTwinFalseAlarmsAreaAndOperatingPoints) {
  json cells = json::array();
  // threshold over pv.sigma: (FA 0.20, 0.90), (0.04, 0.70), (0.00, 0.40)
  // from the twins; the faulty cells' own FA (50%) must not be used.
  for (auto [sigma, det, fa] : {std::tuple{0.1, 90, 20}, {0.3, 70, 4}, {0.5, 40, 0}}) {
    cells.push_back(Cell("threshold", "pv.sigma", sigma, true, det, 50));
    cells.push_back(Cell("threshold", "pv.sigma", sigma, false, 0, fa));
  }
  // cusum without twins: its own false alarms.
  cells.push_back(Cell("cusum", "pv.cusum.threshold", 0.5, true, 80, 1));
  cells.push_back(Cell("cusum", "pv.cusum.threshold", 0.2, true, 95, 10));
  const json roc = RocCurves(cells);
  ASSERT_EQ(roc.size(), 2u);

  const json& t = roc[0];
  EXPECT_EQ(t["detector"], "threshold");
  EXPECT_EQ(t["threshold_key"], "pv.sigma");
  EXPECT_EQ(t["false_alarms_from"], "fault-free twin cells");
  ASSERT_EQ(t["points"].size(), 3u);
  EXPECT_EQ(t["points"][0]["twin_cell"], 1);
  EXPECT_DOUBLE_EQ(t["points"][0]["false_alarm_rate"].get<double>(), 0.20);
  // (0,0) (0,0.4) (0.04,0.7) (0.2,0.9) (1,1): 0 + 0.04*0.55 + 0.16*0.8 + 0.8*0.95.
  EXPECT_NEAR(t["auc"].get<double>(), 0.022 + 0.128 + 0.76, 1e-12);
  EXPECT_EQ(t["false_alarm_range"], json::array({0.0, 0.2}));
  EXPECT_EQ(t["operating_points"]["fa_le_1pct"]["threshold"], 0.5);
  EXPECT_DOUBLE_EQ(t["operating_points"]["fa_le_1pct"]["detection_rate"].get<double>(), 0.4);
  EXPECT_EQ(t["operating_points"]["fa_le_5pct"]["threshold"], 0.3);

  const json& c = roc[1];
  EXPECT_EQ(c["detector"], "cusum");
  EXPECT_EQ(c["false_alarms_from"], "the same cells");
  // Points in threshold order.
  EXPECT_EQ(c["points"][0]["threshold"], 0.2);
  EXPECT_EQ(c["operating_points"]["fa_le_1pct"]["threshold"], 0.5);
  EXPECT_TRUE(c["operating_points"]["fa_le_5pct"]["threshold"] == 0.5);
}

TEST(RocTest, NoCurveWithoutAThresholdKeyOrFaults) {
  json cells = json::array();
  json a = Cell("threshold", "pv.sigma", 0.5, false, 0, 1);
  cells.push_back(a);  // fault-free only
  json b = Cell("threshold", "algorithm", 0.5, true, 10, 1);
  b["params"].erase("algorithm");  // the threshold key is not a param
  cells.push_back(b);
  EXPECT_TRUE(RocCurves(cells).empty());
}

}  // namespace
}  // namespace usvdmpc
