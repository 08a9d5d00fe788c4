// Trial metrics of SPEC §11 on hand-made error series.
#include <cmath>

#include <gtest/gtest.h>

#include "usvdmpc/metrics.h"

namespace usvdmpc {
namespace {

Scenario TwentyStepsWithOneFault() {
  Scenario s;
  s.steps = 20;
  s.success.settle_within = 5;
  s.success.recover_within = 4;
  FaultConfig f;
  f.type = FaultType::kBias;
  f.link = {2, 4};
  f.start = 10;
  f.end = 12;
  f.magnitude = 1.0;
  s.faults.push_back(f);
  return s;
}

TEST(MetricsTest, InBandNeedsHoldConsecutiveStepsOrTheEnd) {
  const std::vector<double> e{1.0, 0.05, 0.05, 0.2, 0.05, 0.05, 0.05, 0.3, 0.05};
  EXPECT_EQ(FirstInBand(e, 0, 0.1, 3), 4);
  EXPECT_EQ(FirstInBand(e, 5, 0.1, 3), 8);  // the last step: in band "to the end"
  EXPECT_EQ(FirstInBand(e, 0, 0.1, 1), 1);
  EXPECT_FALSE(FirstInBand({0.5, 0.5}, 0, 0.1, 3).has_value());
}

TEST(MetricsTest, ConvergenceRecoveryDetectionAndFalseAlarms) {
  const Scenario s = TwentyStepsWithOneFault();
  std::vector<double> e(20, 0.01);
  e[0] = 2.0;
  e[1] = 0.5;  // converged at step 2
  e[11] = 0.4;
  e[12] = 0.3;  // back in band at 13: recovery 3 steps after the start at 10
  const std::vector<Declaration> declared{{11, 2, 4}, {3, 1, 2}};
  const TrialMetrics m = ComputeTrialMetrics(s, e, declared, false);
  ASSERT_TRUE(m.converged_step.has_value());
  EXPECT_EQ(*m.converged_step, 2);
  EXPECT_DOUBLE_EQ(*m.peak_formation_error, 0.4);
  ASSERT_EQ(m.faults.size(), 1u);
  EXPECT_TRUE(m.faults[0].detected);
  EXPECT_EQ(*m.faults[0].detection_delay, 1);
  EXPECT_EQ(*m.faults[0].recovery_steps, 3);
  EXPECT_DOUBLE_EQ(m.faults[0].peak_formation_error, 0.4);
  EXPECT_EQ(m.false_alarms, 1);  // 1->2 at step 3 is on no corrupted link
  EXPECT_TRUE(m.success);
  // RMS over [settle_within, steps).
  double sum = 0.0;
  for (int t = 5; t < 20; ++t) sum += e[t] * e[t];
  EXPECT_NEAR(m.rms_formation_error, std::sqrt(sum / 15), 1e-12);
}

TEST(MetricsTest, SlowRecoveryOrLateConvergenceFails) {
  const Scenario s = TwentyStepsWithOneFault();
  std::vector<double> e(20, 0.01);
  for (int t = 10; t < 15; ++t) e[t] = 0.6;  // back in band at 15: 5 > 4 steps
  TrialMetrics m = ComputeTrialMetrics(s, e, {}, false);
  EXPECT_EQ(*m.faults[0].recovery_steps, 5);
  EXPECT_FALSE(m.faults[0].detected);
  EXPECT_FALSE(m.success);

  std::vector<double> late(20, 0.01);
  for (int t = 0; t < 7; ++t) late[t] = 1.0;  // converges at 7 > settle_within 5
  EXPECT_FALSE(ComputeTrialMetrics(s, late, {}, false).success);
  EXPECT_FALSE(ComputeTrialMetrics(s, std::vector<double>(20, 0.01), {}, true).success);
}

TEST(MetricsTest, DeclarationOutsideTheWindowIsAFalseAlarm) {
  const Scenario s = TwentyStepsWithOneFault();
  // Window [10, 12 + 4) = [10, 16): a declaration of 2->4 at 17 is not a
  // detection, and neither is one before the start.
  const TrialMetrics m =
      ComputeTrialMetrics(s, std::vector<double>(20, 0.01), {{17, 2, 4}, {9, 2, 4}}, false);
  EXPECT_FALSE(m.faults[0].detected);
  EXPECT_EQ(m.false_alarms, 2);
}

TEST(MetricsTest, FaultAfterTheLastStepIsNeitherDetectedNorMissed) {
  const Scenario s = TwentyStepsWithOneFault();
  const std::vector<double> e(8, 0.01);  // a run shortened to 8 steps
  Scenario shortened = s;
  shortened.steps = 8;
  const TrialMetrics m = ComputeTrialMetrics(shortened, e, {}, false);
  ASSERT_EQ(m.faults.size(), 1u);
  EXPECT_FALSE(m.faults[0].in_run);
  EXPECT_FALSE(m.faults[0].recovery_steps.has_value());
}

TEST(MetricsTest, PercentilesInterpolateLinearly) {
  const std::vector<double> v{4, 1, 3, 2, 5};
  EXPECT_DOUBLE_EQ(Percentile(v, 0.5), 3.0);
  EXPECT_DOUBLE_EQ(Percentile(v, 0.25), 2.0);
  EXPECT_DOUBLE_EQ(Percentile(v, 0.9), 4.6);
  const SampleSummary s = Summarize(v);
  EXPECT_EQ(s.count, 5);
  EXPECT_DOUBLE_EQ(s.mean, 3.0);
  EXPECT_DOUBLE_EQ(s.max, 5.0);
  EXPECT_TRUE(std::isnan(Percentile({}, 0.5)));
}

}  // namespace
}  // namespace usvdmpc
