// Trial metrics of SPEC §11 on hand-made error series and event lists,
// where the right answer is obvious, including the edges.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "support/metric_scenarios.h"
#include "usvdmpc/sim/metrics.h"
#include "sim/metrics_internal.h"

namespace usvdmpc {
namespace {

constexpr int kIntMax = std::numeric_limits<int>::max();

TEST(MetricsTest, InBandNeedsHoldConsecutiveStepsOrTheEnd) {
  const std::vector<double> e{1.0, 0.05, 0.05, 0.2, 0.05, 0.05, 0.05, 0.3, 0.05};
  EXPECT_EQ(FirstInBand(e, 0, 0.1, 3), 4);
  EXPECT_EQ(FirstInBand(e, 5, 0.1, 3), 8);  // 7 is out; the last step is in band to the end
  EXPECT_EQ(FirstInBand({1.0, 0.05, 0.05, 0.2, 0.05}, 3, 0.1, 3), 4);  // "to the end"
  EXPECT_EQ(FirstInBand(e, 0, 0.1, 1), 1);
  EXPECT_FALSE(FirstInBand({0.5, 0.5}, 0, 0.1, 3).has_value());
  // A hold longer than the series: in band to the end.
  EXPECT_EQ(FirstInBand({0.5, 0.05, 0.05}, 0, 0.1, kIntMax), 1);
  // NaN is never in band.
  EXPECT_FALSE(FirstInBand({std::nan("")}, 0, 0.1, 1).has_value());
}

TEST(MetricsTest, FirstInBandFromASplitRunStartsAtFrom) {
  const std::vector<double> e{0.05, 0.05, 0.05, 0.05, 0.05};
  EXPECT_EQ(FirstInBand(e, 2, 0.1, 3), 2);
}

TEST(MetricsTest, ConvergenceDetectionRecoveryAndFalseAlarms) {
  const Scenario s = TwentyStepsWithOneFault();
  const std::vector<double> e = Series({11, 12});  // onset 11, back at 13
  // 2->4 at 11 (in A), 1->2 at 3 (no fault's link).
  const TrialMetrics m = ComputeTrialMetrics(s, e, {Declared(11, 2, 4), Declared(3, 1, 2)}, false);
  ASSERT_TRUE(m.converged_step.has_value());
  EXPECT_EQ(*m.converged_step, 2);
  EXPECT_DOUBLE_EQ(*m.peak_formation_error, 0.5);
  ASSERT_EQ(m.faults.size(), 1u);
  const FaultMetrics& f = m.faults[0];
  EXPECT_TRUE(f.detected);
  EXPECT_EQ(f.detection_delay, 1);
  EXPECT_FALSE(f.detected_late);
  EXPECT_EQ(f.onset, 11);
  EXPECT_EQ(f.recovery_steps, 3);  // from the start (10) to 13
  EXPECT_EQ(f.out_of_band_steps, 2);
  EXPECT_DOUBLE_EQ(f.peak_formation_error, 0.5);
  EXPECT_EQ(m.false_alarms, 1);
  ASSERT_EQ(m.excursions.size(), 1u);
  EXPECT_EQ(m.excursions[0].start, 11);
  EXPECT_EQ(m.excursions[0].length, 2);
  EXPECT_TRUE(m.success);
  double sum = 0.0;
  for (int t = 5; t < 20; ++t) sum += e[t] * e[t];
  EXPECT_NEAR(m.rms_formation_error, std::sqrt(sum / 15), 1e-15);
}

// The replay case of the issue: E is in band when the fault starts and
// leaves it later. Recovery counts from the onset, not the start.
TEST(MetricsTest, OnsetAfterTheStartThatNeverRecoversFails) {
  const Scenario s = TwentyStepsWithOneFault();
  const std::vector<double> e = Series({13, 14, 15, 16, 17, 18, 19});
  const TrialMetrics m = ComputeTrialMetrics(s, e, {}, false);
  const FaultMetrics& f = m.faults[0];
  EXPECT_EQ(f.onset, 13);
  EXPECT_FALSE(f.recovery_steps.has_value());  // out of band at W's last step (15)
  EXPECT_EQ(f.out_of_band_steps, 3);           // 13, 14, 15 of W = [10, 16)
  ASSERT_EQ(m.excursions.size(), 1u);
  EXPECT_FALSE(m.excursions[0].length.has_value());
  EXPECT_TRUE(m.unrecovered());
  EXPECT_FALSE(m.success);
}

TEST(MetricsTest, NoOnsetMeansRecoveryZero) {
  const Scenario s = TwentyStepsWithOneFault();
  const TrialMetrics m = ComputeTrialMetrics(s, Series({}), {Declared(10, 2, 4)}, false);
  EXPECT_FALSE(m.faults[0].onset.has_value());
  EXPECT_EQ(m.faults[0].recovery_steps, 0);
  EXPECT_EQ(m.faults[0].out_of_band_steps, 0);
  EXPECT_EQ(m.faults[0].detection_delay, 0);  // on the first corrupted message
  EXPECT_TRUE(m.success);
}

TEST(MetricsTest, RecoveryIsToTheFirstStepThatStaysInBandToTheEndOfW) {
  const Scenario s = TwentyStepsWithOneFault();
  // Out at 10, in at 11, out again at 12, then in band: t_r = 13.
  const TrialMetrics m = ComputeTrialMetrics(s, Series({10, 12}), {}, false);
  EXPECT_EQ(m.faults[0].onset, 10);
  EXPECT_EQ(m.faults[0].recovery_steps, 3);
  EXPECT_EQ(m.faults[0].out_of_band_steps, 2);
}

TEST(MetricsTest, TwoExcursionsAndADipThatDoesNotHold) {
  const Scenario s = TwentyStepsWithOneFault();
  // Excursion 1: 7..11 with a one-step dip at 9 (hold 3 not met): in band at
  // 12, length 5. Excursion 2: 17 alone, back at 18 (in band to the end).
  const std::vector<double> e = Series({7, 8, 10, 11, 17});
  const TrialMetrics m = ComputeTrialMetrics(s, e, {}, false);
  EXPECT_EQ(m.converged_step, 2);
  ASSERT_EQ(m.excursions.size(), 2u);
  EXPECT_EQ(m.excursions[0].start, 7);
  EXPECT_EQ(m.excursions[0].length, 5);
  EXPECT_EQ(m.excursions[1].start, 17);
  EXPECT_EQ(m.excursions[1].length, 1);
  EXPECT_EQ(m.longest_excursion(), 5);
  EXPECT_FALSE(m.unrecovered());
  // 5 > recover_within = 4: an excursion too long fails the trial.
  EXPECT_FALSE(m.success);
  Scenario lenient = s;
  lenient.success.recover_within = 5;
  EXPECT_TRUE(ComputeTrialMetrics(lenient, e, {}, false).success);
}

TEST(MetricsTest, AnOpenExcursionAtTheLastStepIsUnrecovered) {
  const Scenario s = TwentyStepsWithOneFault();
  const TrialMetrics m = ComputeTrialMetrics(s, Series({19}), {}, false);
  ASSERT_EQ(m.excursions.size(), 1u);
  EXPECT_EQ(m.excursions[0].start, 19);
  EXPECT_FALSE(m.excursions[0].length.has_value());
  EXPECT_FALSE(m.success);
}

TEST(MetricsTest, LateDetectionIsReportedApartAndIsNotAFalseAlarm) {
  const Scenario s = TwentyStepsWithOneFault();
  // A = [10, 12): a declaration at 12 (the step the fault ends) is late.
  const TrialMetrics m = ComputeTrialMetrics(s, Series({}), {Declared(12, 2, 4)}, false);
  EXPECT_FALSE(m.faults[0].detected);
  EXPECT_FALSE(m.faults[0].detection_delay.has_value());
  EXPECT_TRUE(m.faults[0].detected_late);
  EXPECT_EQ(m.faults[0].late_after_end, 0);
  EXPECT_EQ(m.false_alarms, 0);
  // The last step of W (15) is still late; 16 is outside W.
  EXPECT_TRUE(
      ComputeTrialMetrics(s, Series({}), {Declared(15, 2, 4)}, false).faults[0].detected_late);
  const TrialMetrics after = ComputeTrialMetrics(s, Series({}), {Declared(16, 2, 4)}, false);
  EXPECT_FALSE(after.faults[0].detected_late);
  EXPECT_EQ(after.false_alarms, 1);
}

TEST(MetricsTest, DetectionWhileActiveWinsOverALateOne) {
  const Scenario s = TwentyStepsWithOneFault();
  const TrialMetrics m =
      ComputeTrialMetrics(s, Series({}), {Declared(13, 2, 4), Declared(11, 2, 4)}, false);
  EXPECT_TRUE(m.faults[0].detected);
  EXPECT_EQ(m.faults[0].detection_delay, 1);
  EXPECT_FALSE(m.faults[0].detected_late);
  EXPECT_EQ(m.false_alarms, 0);  // both are explained by the fault
}

TEST(MetricsTest, DeclarationsBeforeTheStartAfterWOrOnAnotherLinkAreFalseAlarms) {
  const Scenario s = TwentyStepsWithOneFault();
  const TrialMetrics m = ComputeTrialMetrics(
      s, Series({}), {Declared(9, 2, 4), Declared(17, 2, 4), Declared(11, 3, 5), Declared(0, 1, 2)},
      false);
  EXPECT_FALSE(m.faults[0].detected);
  EXPECT_FALSE(m.faults[0].detected_late);
  EXPECT_EQ(m.false_alarms, 4);
}

TEST(MetricsTest, ACompromisedVesselCorruptsEveryLinkOutOfIt) {
  Scenario s = TwentyStepsWithOneFault();
  s.faults[0].type = FaultType::kCompromised;
  s.faults[0].agent = 3;  // 3->5, 3->6 (paper topology)
  const TrialMetrics m =
      ComputeTrialMetrics(s, Series({}), {Declared(10, 3, 6), Declared(11, 3, 5)}, false);
  EXPECT_TRUE(m.faults[0].detected);
  EXPECT_EQ(m.false_alarms, 0);
}

TEST(MetricsTest, WindowsAreCutAtTheLastStepRun) {
  Scenario s = TwentyStepsWithOneFault();
  s.faults[0].start = 17;
  s.faults[0].end = 30;  // beyond the 20 steps: W = [17, 20)
  const TrialMetrics m = ComputeTrialMetrics(s, Series({17, 18}), {Declared(19, 2, 4)}, false);
  EXPECT_TRUE(m.faults[0].detected);
  EXPECT_EQ(m.faults[0].onset, 17);
  EXPECT_EQ(m.faults[0].out_of_band_steps, 2);
  EXPECT_EQ(m.faults[0].recovery_steps, 2);  // in band at 19, W's last step
}

TEST(MetricsTest, FaultAfterTheLastStepIsNeitherDetectedNorMissed) {
  Scenario s = TwentyStepsWithOneFault();
  s.steps = 8;
  const TrialMetrics m = ComputeTrialMetrics(s, std::vector<double>(8, 0.01), {}, false);
  ASSERT_EQ(m.faults.size(), 1u);
  EXPECT_FALSE(m.faults[0].in_run);
  EXPECT_FALSE(m.faults[0].recovery_steps.has_value());
}

// Accepted values at INT_MAX must not overflow (UBSan guards this test too).
TEST(MetricsTest, LargestAcceptedWindowsDoNotOverflow) {
  Scenario s = TwentyStepsWithOneFault();
  s.faults[0].end = kIntMax;
  s.success.recover_within = kIntMax;
  s.success.hold = kIntMax;
  s.success.settle_within = kIntMax;
  const TrialMetrics m =
      ComputeTrialMetrics(s, Series({12}), {Declared(11, 2, 4), Declared(19, 2, 4)}, false);
  EXPECT_TRUE(m.faults[0].detected);
  EXPECT_EQ(m.faults[0].detection_delay, 1);
  EXPECT_EQ(m.faults[0].onset, 12);
  EXPECT_EQ(m.faults[0].recovery_steps, 3);
  EXPECT_EQ(m.false_alarms, 0);
  EXPECT_TRUE(std::isnan(m.rms_formation_error));  // [settle_within, steps) is empty
  // With hold INT_MAX, in band means "to the end": converged at 13.
  EXPECT_EQ(m.converged_step, 13);
}

TEST(MetricsTest, SlowConvergenceFails) {
  const Scenario s = TwentyStepsWithOneFault();
  std::vector<double> late(20, 0.01);
  for (int t = 0; t < 7; ++t) late[t] = 1.0;  // converges at 7 > settle_within 5
  EXPECT_FALSE(ComputeTrialMetrics(s, late, {}, false).success);
}

TEST(MetricsTest, NonFiniteErrorIsDivergenceNeverSuccess) {
  const Scenario s = TwentyStepsWithOneFault();
  std::vector<double> e = Series({});
  e[15] = std::nan("");
  const TrialMetrics m = ComputeTrialMetrics(s, e, {}, false);
  EXPECT_TRUE(m.diverged);
  EXPECT_FALSE(m.success);
  EXPECT_FALSE(ComputeTrialMetrics(s, Series({}), {}, true).success);
  EXPECT_TRUE(ComputeTrialMetrics(s, Series({}), {}, true).diverged);
  // A trial stopped early (diverged) has fewer steps than the scenario.
  EXPECT_FALSE(ComputeTrialMetrics(s, std::vector<double>(12, 0.01), {}, false).success);
}

TEST(MetricsTest, IsolatedVesselsAreReportedBesideSuccess) {
  const Scenario s = TwentyStepsWithOneFault();
  TrialOutcome outcome;
  const std::vector<double> e = Series({});
  const std::vector<Declaration> none;
  outcome.formation_error = &e;
  outcome.declarations = &none;
  outcome.isolated_vessels = 2;
  const TrialMetrics m = ComputeTrialMetrics(s, outcome);
  EXPECT_EQ(m.isolated_vessels, 2);
  EXPECT_TRUE(m.success);  // an isolated fleet can look in formation
}

TEST(MetricsTest, AVesselOnItsFallbackAloneIsNeverASuccess) {
  const Scenario s = TwentyStepsWithOneFault();
  TrialOutcome outcome;
  const std::vector<double> e = Series({});
  const std::vector<Declaration> none;
  outcome.formation_error = &e;
  outcome.declarations = &none;
  ASSERT_TRUE(ComputeTrialMetrics(s, outcome).success);
  outcome.vessels_on_fallback = 1;  // every solve of one of its layers failed
  const TrialMetrics m = ComputeTrialMetrics(s, outcome);
  EXPECT_FALSE(m.success);
  EXPECT_FALSE(m.diverged);
  EXPECT_EQ(m.final_formation_error, e.back());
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
