// Each fault type of SPEC §6.3 changes the delivered message as specified.
#include <cmath>

#include <gtest/gtest.h>

#include "usvdmpc/base/geometry.h"
#include "usvdmpc/net/network.h"
#include "net/channel.h"

namespace usvdmpc {
namespace {

Message SampleMessage(int sent_step) {
  Message m;
  m.sent_step = sent_step;
  m.pose = Eigen::Vector3d(10.0, 5.0, 0.1);
  for (int k = 0; k <= 5; ++k) m.assumed.emplace_back(12.0 + 2.0 * k, 5.0, 0.0);
  m.reference = Eigen::Vector2d(14.0, 8.0);
  return m;
}

Scenario WithFault(FaultType type, double magnitude, double direction = 0.0) {
  Scenario s;
  FaultConfig f;
  f.type = type;
  if (IsLinkFault(type)) {
    f.link = {2, 4};
  } else {
    f.agent = 2;
  }
  f.start = 10;
  f.end = 15;
  f.magnitude = magnitude;
  f.direction = direction;
  s.faults.push_back(f);
  return s;
}

std::optional<Message> Deliver(const Scenario& s, int sender, int receiver, int t,
                               std::vector<std::optional<Message>>* store) {
  return DeliverMessage(s, sender, receiver, t, SampleMessage(t), 7, 3, store);
}

void ExpectShifted(const Message& got, const Message& genuine, const Eigen::Vector2d& shift) {
  EXPECT_NEAR((got.pose.head<2>() - genuine.pose.head<2>() - shift).norm(), 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(got.pose.z(), genuine.pose.z());  // headings are not positions
  for (size_t k = 0; k < got.assumed.size(); ++k) {
    EXPECT_NEAR((got.assumed[k].head<2>() - genuine.assumed[k].head<2>() - shift).norm(), 0.0,
                1e-12);
  }
  EXPECT_NEAR((got.reference - genuine.reference - shift).norm(), 0.0, 1e-12);
}

TEST(NetworkTest, BiasShiftsEveryPositionOnlyInsideTheWindowAndOnlyOnItsLink) {
  const Scenario s = WithFault(FaultType::kBias, 1.0, kPi / 2);
  std::vector<std::optional<Message>> store(1);
  ExpectShifted(*Deliver(s, 1, 3, 10, &store), SampleMessage(10), {0.0, 1.0});
  ExpectShifted(*Deliver(s, 1, 3, 14, &store), SampleMessage(14), {0.0, 1.0});
  ExpectShifted(*Deliver(s, 1, 3, 9, &store), SampleMessage(9), {0.0, 0.0});
  ExpectShifted(*Deliver(s, 1, 3, 15, &store), SampleMessage(15), {0.0, 0.0});
  ExpectShifted(*Deliver(s, 1, 4, 12, &store), SampleMessage(12), {0.0, 0.0});
}

TEST(NetworkTest, RampGrowsByItsMagnitudeEachStep) {
  const Scenario s = WithFault(FaultType::kRamp, 0.2, 0.0);
  std::vector<std::optional<Message>> store(1);
  ExpectShifted(*Deliver(s, 1, 3, 10, &store), SampleMessage(10), {0.2, 0.0});
  ExpectShifted(*Deliver(s, 1, 3, 12, &store), SampleMessage(12), {0.6, 0.0});
}

TEST(NetworkTest, NoiseIsGaussianWithTheGivenStdAndReproducible) {
  const Scenario s = WithFault(FaultType::kNoise, 0.3);
  std::vector<std::optional<Message>> store(1);
  const Message a = *Deliver(s, 1, 3, 11, &store);
  const Message b = *Deliver(s, 1, 3, 11, &store);
  EXPECT_EQ(a.pose, b.pose);  // same (seed, trial, fault, step): same noise
  const Message c = *Deliver(s, 1, 3, 12, &store);
  EXPECT_NE(a.pose, c.pose);
  // Pool the offsets of many steps and trials: std within a few percent.
  double sum = 0.0, sum_sq = 0.0;
  int count = 0;
  Scenario wide = s;
  wide.faults[0].end = 100000;
  for (int t = 10; t < 4010; ++t) {
    const Message genuine = SampleMessage(t);
    const Message m = *DeliverMessage(wide, 1, 3, t, genuine, 1, 2, &store);
    for (size_t k = 0; k < m.assumed.size(); ++k) {
      for (int a2 = 0; a2 < 2; ++a2) {
        const double e = m.assumed[k][a2] - genuine.assumed[k][a2];
        sum += e;
        sum_sq += e * e;
        ++count;
      }
    }
  }
  const double mean = sum / count;
  EXPECT_NEAR(mean, 0.0, 0.01);
  EXPECT_NEAR(std::sqrt(sum_sq / count - mean * mean), 0.3, 0.01);
}

TEST(NetworkTest, ReplayDeliversTheStartMessageAgainAsIfNew) {
  const Scenario s = WithFault(FaultType::kReplay, 0.0);
  std::vector<std::optional<Message>> store(1);
  Message at_start = SampleMessage(10);
  at_start.pose.x() = 99.0;
  const Message first = *DeliverMessage(s, 1, 3, 10, at_start, 0, 0, &store);
  EXPECT_EQ(first.pose.x(), 99.0);  // the genuine message of the start step
  const Message later = *Deliver(s, 1, 3, 13, &store);
  EXPECT_EQ(later.pose.x(), 99.0);
  EXPECT_EQ(later.sent_step, 13);
  const Message after = *Deliver(s, 1, 3, 15, &store);
  EXPECT_EQ(after.pose.x(), 10.0);
}

TEST(NetworkTest, DropDeliversNothingInsideTheWindow) {
  const Scenario s = WithFault(FaultType::kDrop, 0.0);
  std::vector<std::optional<Message>> store(1);
  EXPECT_FALSE(Deliver(s, 1, 3, 12, &store).has_value());
  EXPECT_TRUE(Deliver(s, 1, 3, 15, &store).has_value());
  EXPECT_TRUE(Deliver(s, 1, 4, 12, &store).has_value());
}

TEST(NetworkTest, CompromisedVesselBiasesAllItsOutgoingLinks) {
  const Scenario s = WithFault(FaultType::kCompromised, 0.5, kPi);
  std::vector<std::optional<Message>> store(1);
  ExpectShifted(*Deliver(s, 1, 3, 12, &store), SampleMessage(12), {-0.5, 0.0});
  ExpectShifted(*Deliver(s, 1, 4, 12, &store), SampleMessage(12), {-0.5, 0.0});
  ExpectShifted(*Deliver(s, 0, 1, 12, &store), SampleMessage(12), {0.0, 0.0});
}

TEST(NetworkTest, ActuatorFaultLeavesMessagesAlone) {
  const Scenario s = WithFault(FaultType::kActuator, 0.5);
  std::vector<std::optional<Message>> store(1);
  ExpectShifted(*Deliver(s, 1, 3, 12, &store), SampleMessage(12), {0.0, 0.0});
}

TEST(NetworkTest, StaleMessageIsAdvancedInTime) {
  const Message m = SampleMessage(4);  // assumed[k] is for step 5 + k
  EXPECT_EQ(PredictedPose(m, 5), m.assumed[0]);
  EXPECT_EQ(PredictedPose(m, 8), m.assumed[3]);
  // Beyond the horizon: extrapolated at the last segment's velocity.
  EXPECT_NEAR(PredictedPose(m, 12).x(), m.assumed[5].x() + 2 * 2.0, 1e-12);
  const Eigen::Vector2d path_step(2.0, 0.0);
  EXPECT_NEAR(AdvancedReference(m, 7, path_step).x(), 14.0 + 2 * 2.0, 1e-12);
}

}  // namespace
}  // namespace usvdmpc
