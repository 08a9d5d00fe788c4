// Collisions (metrics.h ClosestPair, ComputeSeparation): the closest pair on
// hand-made positions, the trial's minimum and steps below the safety
// distance on hand-made series with their edges, the success rule, and the
// paper scenario, whose vessels 1 and 5 start at the same point (SPEC D13).
#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "usvdmpc/sim/metrics.h"
#include "sim/metrics_internal.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(ClosestPairTest, FindsTheNearestTwoOfThree) {
  const PairSeparation d = ClosestPair({{0.0, 0.0}, {3.0, 4.0}, {0.0, 1.5}});
  EXPECT_DOUBLE_EQ(d.distance, 1.5);
  EXPECT_EQ(d.first, 1);
  EXPECT_EQ(d.second, 3);
  // 3-4-5: the pair (2, 3) is sqrt(9 + 6.25) away, (1, 2) 5.
  const PairSeparation far = ClosestPair({{0.0, 0.0}, {3.0, 4.0}});
  EXPECT_DOUBLE_EQ(far.distance, 5.0);
}

TEST(ClosestPairTest, TiesGoToTheFirstPairAndCoincidentVesselsAreZeroApart) {
  const PairSeparation tie = ClosestPair({{0.0, 0.0}, {1.0, 0.0}, {2.0, 0.0}});
  EXPECT_DOUBLE_EQ(tie.distance, 1.0);
  EXPECT_EQ(tie.first, 1);
  EXPECT_EQ(tie.second, 2);
  const PairSeparation same = ClosestPair({{2.0, 8.0}, {2.0, 9.0}, {2.0, 8.0}});
  EXPECT_EQ(same.distance, 0.0);
  EXPECT_EQ(same.first, 1);
  EXPECT_EQ(same.second, 3);
}

TEST(ClosestPairTest, OneVesselHasNoPairAndNaNNeverWins) {
  const PairSeparation one = ClosestPair({{1.0, 1.0}});
  EXPECT_EQ(one.distance, kInf);
  EXPECT_EQ(one.first, 0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const PairSeparation with_nan = ClosestPair({{nan, 0.0}, {0.0, 0.0}, {0.0, 2.0}});
  EXPECT_DOUBLE_EQ(with_nan.distance, 2.0);
  EXPECT_EQ(with_nan.first, 2);
}

std::vector<PairSeparation> Series(const std::vector<double>& distances) {
  std::vector<PairSeparation> out;
  for (size_t t = 0; t < distances.size(); ++t) {
    out.push_back({distances[t], 1, static_cast<int>(t % 3) + 2});
  }
  return out;
}

TEST(ComputeSeparationTest, MinimumAtItsFirstStepAndStrictlyBelowTheSafetyDistance) {
  const SeparationMetrics m = ComputeSeparation(Series({2.0, 0.5, 0.3, 0.5, 0.3, 1.0}), 0.5);
  ASSERT_TRUE(m.min_distance);
  EXPECT_DOUBLE_EQ(*m.min_distance, 0.3);
  EXPECT_EQ(*m.step, 2);  // the first of the two steps at 0.3
  EXPECT_EQ(m.vessels, (std::array<int, 2>{1, 4}));
  EXPECT_EQ(m.steps_below_safety, 2);  // 0.3 twice; 0.5 is not below 0.5
  EXPECT_TRUE(m.collision());
}

TEST(ComputeSeparationTest, ZeroSafetyDistanceNeverCountsEvenAtZeroDistance) {
  const SeparationMetrics m = ComputeSeparation(Series({0.0, 1.0}), 0.0);
  EXPECT_EQ(*m.min_distance, 0.0);
  EXPECT_EQ(m.steps_below_safety, 0);
  EXPECT_FALSE(m.collision());
}

TEST(ComputeSeparationTest, NoPairOrNoStepGivesNoMinimum) {
  EXPECT_FALSE(ComputeSeparation({}, 1.0).min_distance);
  const SeparationMetrics single = ComputeSeparation({PairSeparation{}, PairSeparation{}}, 1.0);
  EXPECT_FALSE(single.min_distance);
  EXPECT_EQ(single.steps_below_safety, 0);
}

TEST(ComputeSeparationTest, ACollisionFailsTheTrialOnlyWhenAsked) {
  Scenario s;
  s.steps = 4;
  s.success.settle_within = 0;
  s.success.safety_distance = 0.5;
  const std::vector<double> e{0.0, 0.0, 0.0, 0.0};  // in formation all along
  const std::vector<Declaration> none;
  const std::vector<PairSeparation> close = Series({1.0, 0.4, 1.0, 1.0});
  TrialOutcome outcome;
  outcome.formation_error = &e;
  outcome.declarations = &none;
  outcome.separation = &close;
  TrialMetrics m = ComputeTrialMetrics(s, outcome);
  EXPECT_TRUE(m.success);
  EXPECT_EQ(m.separation.steps_below_safety, 1);
  s.success.fail_on_collision = true;
  m = ComputeTrialMetrics(s, outcome);
  EXPECT_FALSE(m.success);
  const std::vector<PairSeparation> apart = Series({1.0, 0.6, 1.0, 1.0});
  outcome.separation = &apart;
  EXPECT_TRUE(ComputeTrialMetrics(s, outcome).success);
}

TEST(SeparationEndToEndTest, PaperVesselsOneAndFiveStartAtTheSamePoint) {
  Scenario s = ScenarioFromJson(nlohmann::json{{"steps", 12}}, "test");
  s.success.safety_distance = 0.5;
  TrialWorkspace ws;
  const TrialResult r = RunTrial(s, TrialOptions{}, &ws);
  ASSERT_EQ(r.separation.size(), 12u);
  EXPECT_EQ(r.separation[0].distance, 0.0);
  EXPECT_EQ(r.separation[0].first, 1);
  EXPECT_EQ(r.separation[0].second, 5);
  const SeparationMetrics& m = r.metrics.separation;
  EXPECT_EQ(*m.min_distance, 0.0);
  EXPECT_EQ(*m.step, 0);
  EXPECT_EQ(m.vessels, (std::array<int, 2>{1, 5}));
  EXPECT_GE(m.steps_below_safety, 1);
  // In formation the closest slots are sqrt(2) apart ((0, 0) and (-1, +-1)).
  EXPECT_NEAR(r.separation.back().distance, std::sqrt(2.0), 1e-3);
}

}  // namespace
}  // namespace usvdmpc
