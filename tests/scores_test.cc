// The robustness scores (metrics.h RobustnessScores) on hand-made error
// series and declarations where the right value is obvious, and their JSON
// round trip.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "support/metric_scenarios.h"
#include "usvdmpc/sim/metrics.h"
#include "usvdmpc/io/run_output.h"
#include "usvdmpc/mc/summary.h"

namespace usvdmpc {
namespace {

TEST(ScoresTest, UndetectedFaultCostsItsWholeWindow) {
  const TrialMetrics m =
      ComputeTrialMetrics(TwentyStepsWithOneFault(), Series({11, 12}, 0.5), {}, false);
  EXPECT_DOUBLE_EQ(m.scores.margin, 0.1 - 0.5);
  EXPECT_DOUBLE_EQ(m.scores.stealth_margin, 0.1 - 0.5);
  EXPECT_DOUBLE_EQ(m.scores.detection_delay, 6.0);  // censored at |W|
}

TEST(ScoresTest, DetectionOnTheFirstMessageLeavesOnlyThePreFaultError) {
  // Declared at 10 (delay 0): the damage at 11-12 came after it.
  const TrialMetrics m = ComputeTrialMetrics(TwentyStepsWithOneFault(), Series({11, 12}, 0.5),
                                             {Declared(10, 2, 4)}, false);
  EXPECT_DOUBLE_EQ(m.scores.margin, 0.1 - 0.5);
  EXPECT_DOUBLE_EQ(m.scores.stealth_margin, 0.1 - 0.01);
  EXPECT_DOUBLE_EQ(m.scores.detection_delay, 0.0);
}

TEST(ScoresTest, DamageUpToTheDeclarationStepCounts) {
  // E(11) = 0.3 is what messages accepted before the declaration at 11 did;
  // E(12) = 0.5 is not counted.
  std::vector<double> e = Series({12}, 0.5);
  e[11] = 0.3;
  const TrialMetrics m =
      ComputeTrialMetrics(TwentyStepsWithOneFault(), e, {Declared(11, 2, 4)}, false);
  EXPECT_DOUBLE_EQ(m.scores.stealth_margin, 0.1 - 0.3);
  EXPECT_DOUBLE_EQ(m.scores.margin, 0.1 - 0.5);
  EXPECT_DOUBLE_EQ(m.scores.detection_delay, 1.0);
}

TEST(ScoresTest, LateDetectionAndOtherLinksAreNotDetections) {
  // 2->4 declared only at 13 (after end = 12) and 1->2 at 10: neither is a
  // detection of the fault.
  const TrialMetrics m = ComputeTrialMetrics(TwentyStepsWithOneFault(), Series({14}, 0.7),
                                             {Declared(13, 2, 4), Declared(10, 1, 2)}, false);
  EXPECT_TRUE(m.faults[0].detected_late);
  EXPECT_DOUBLE_EQ(m.scores.stealth_margin, 0.1 - 0.7);
  EXPECT_DOUBLE_EQ(m.scores.detection_delay, 6.0);
}

TEST(ScoresTest, SeveralFaultsGiveTheWorstOfThem) {
  Scenario s = TwentyStepsWithOneFault();
  FaultConfig g = s.faults[0];
  g.link = {3, 6};
  g.start = 4;  // W = [4, 10): |W| = 6 (end 6 + 4)
  g.end = 6;
  s.faults.push_back(g);
  // Fault 0 (W [10, 16)): 0.4 at 13, detected at 10. Fault 1 (W [4, 10)):
  // 0.25 at 5, undetected.
  std::vector<double> e = Series({13}, 0.4);
  e[5] = 0.25;
  const TrialMetrics m = ComputeTrialMetrics(s, e, {Declared(10, 2, 4)}, false);
  EXPECT_DOUBLE_EQ(m.scores.margin, 0.1 - 0.4);           // fault 0's window
  EXPECT_DOUBLE_EQ(m.scores.stealth_margin, 0.1 - 0.25);  // fault 1, never seen
  EXPECT_DOUBLE_EQ(m.scores.detection_delay, 6.0);        // fault 1's |W|
}

TEST(ScoresTest, WithoutAFaultTheyAreTheFaultFreeMargin) {
  Scenario s = TwentyStepsWithOneFault();
  s.faults.clear();
  // The converging start (before settle_within = 5) does not count.
  const TrialMetrics m = ComputeTrialMetrics(s, Series({15}, 0.3), {}, false);
  EXPECT_DOUBLE_EQ(m.scores.margin, 0.1 - 0.3);
  EXPECT_DOUBLE_EQ(m.scores.stealth_margin, 0.1 - 0.3);
  EXPECT_DOUBLE_EQ(m.scores.detection_delay, 0.0);
  // A fault that starts after the last step run is no fault.
  Scenario late = TwentyStepsWithOneFault();
  late.faults[0].start = 25;
  late.faults[0].end = 30;
  EXPECT_DOUBLE_EQ(ComputeTrialMetrics(late, Series({15}, 0.3), {}, false).scores.margin,
                   0.1 - 0.3);
  // A run shorter than settle_within: its last step.
  Scenario short_run = s;
  short_run.steps = 3;
  EXPECT_DOUBLE_EQ(ComputeTrialMetrics(short_run, {2.0, 0.5, 0.05}, {}, false).scores.margin,
                   0.1 - 0.05);
}

TEST(ScoresTest, DivergenceIsCappedAndFinite) {
  std::vector<double> e = Series({}, 0.0);
  e[11] = 500.0;
  e[12] = std::numeric_limits<double>::quiet_NaN();
  const TrialMetrics m = ComputeTrialMetrics(TwentyStepsWithOneFault(), e, {}, true);
  EXPECT_DOUBLE_EQ(m.scores.margin, 0.1 - 100.0);
  EXPECT_DOUBLE_EQ(m.scores.stealth_margin, 0.1 - 100.0);
}

TEST(ScoresTest, NamesRoundTrip) {
  for (ScoreKind k : kAllScores) EXPECT_EQ(ScoreKindFromString(ToString(k)), k);
  EXPECT_FALSE(ScoreKindFromString("robustness").has_value());
}

TEST(ScoresTest, JsonRoundTripIsExact) {
  std::vector<double> e = Series({12}, 0.5);
  e[11] = 0.1 + 1.0 / 3.0;
  const TrialMetrics m =
      ComputeTrialMetrics(TwentyStepsWithOneFault(), e, {Declared(11, 2, 4)}, false);
  const nlohmann::json j = TrialMetricsJson(m);
  ASSERT_TRUE(j.contains("scores"));
  const TrialMetrics back = TrialMetricsFromJson(nlohmann::json::parse(j.dump()), "t");
  EXPECT_EQ(back.scores.stealth_margin, m.scores.stealth_margin);
  EXPECT_EQ(TrialMetricsJson(back), j);
  // Lines from before the scores: read without them.
  nlohmann::json old = j;
  old.erase("scores");
  EXPECT_TRUE(std::isnan(TrialMetricsFromJson(old, "t").scores.margin));
}

}  // namespace
}  // namespace usvdmpc
