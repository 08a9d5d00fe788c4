// Message loss (network.h MessageLost, SPEC §15 `network`): Bernoulli per
// message at the link's probability, from the trial's stream; a lost message
// never reaches its receiver, so it is never verified, not even a corrupted
// one; loss 0 changes nothing.
#include <array>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "usvdmpc/net/network.h"
#include "net/channel.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc {
namespace {

LinkNetworkConfig LossOnLink(std::array<int, 2> link, double loss) {
  LinkNetworkConfig l;
  l.link = link;
  l.loss = loss;
  return l;
}

TEST(MessageLostTest, ProbabilitiesZeroAndOneAndTheRateBetween) {
  NetworkConfig network;
  network.loss = 0.25;
  network.links = {LossOnLink({2, 4}, 1.0), LossOnLink({1, 3}, 0.0)};
  int lost = 0;
  const int n = 20000;
  for (int t = 0; t < n; ++t) {
    EXPECT_TRUE(MessageLost(network, 1, 3, t, 9, 1));
    EXPECT_FALSE(MessageLost(network, 0, 2, t, 9, 1));
    lost += MessageLost(network, 0, 1, t, 9, 1) ? 1 : 0;
  }
  // 20,000 draws at 0.25: the binomial std is 0.003.
  EXPECT_NEAR(static_cast<double>(lost) / n, 0.25, 0.012);
}

TEST(MessageLostTest, EachMessageDependsOnItsSeedTrialLinkAndStepAlone) {
  NetworkConfig network;
  network.loss = 0.5;
  int differ_trial = 0, differ_link = 0;
  for (int t = 0; t < 200; ++t) {
    EXPECT_EQ(MessageLost(network, 0, 1, t, 4, 7), MessageLost(network, 0, 1, t, 4, 7));
    differ_trial += MessageLost(network, 0, 1, t, 4, 7) != MessageLost(network, 0, 1, t, 4, 8);
    differ_link += MessageLost(network, 0, 1, t, 4, 7) != MessageLost(network, 1, 0, t, 4, 7);
  }
  // Independent fair coins disagree about half the time.
  EXPECT_GT(differ_trial, 60);
  EXPECT_GT(differ_link, 60);
}

Scenario Paper(nlohmann::json doc) {
  if (!doc.contains("steps")) doc["steps"] = 30;
  return ScenarioFromJson(doc, "test");
}

// The senders each receiver verified at each step: verified[i][t].
std::vector<std::vector<std::vector<int>>> Verified(const TrialResult& r) {
  std::vector<std::vector<std::vector<int>>> out(r.vessels.size());
  for (size_t i = 0; i < r.vessels.size(); ++i) {
    for (const auto& step : r.vessels[i].residuals) {
      std::vector<int> senders;
      for (const ResidualRecord& rec : step) senders.push_back(rec.sender);
      out[i].push_back(senders);
    }
  }
  return out;
}

TEST(MessageLossTrialTest, ALostMessageIsNeverVerifiedEvenWhenCorrupted) {
  // Every message 2 -> 4 is lost while a bias fault corrupts them all; the
  // drop timeout is long enough that the link is never declared dropped.
  const Scenario s = Paper({{"pv", {{"drop_timeout", 1000}}},
                            {"network", {{"links", {{{"link", {2, 4}}, {"loss", 1.0}}}}}},
                            {"faults",
                             {{{"type", "bias"}, {"link", {2, 4}}, {"start", 5}, {"end", 25},
                               {"magnitude", 1.0}, {"direction", 1.5707963267948966}}}}});
  TrialWorkspace ws;
  const TrialResult r = RunTrial(s, TrialOptions{}, &ws);
  const auto verified = Verified(r);
  ASSERT_EQ(verified[3].size(), 30u);
  for (int t = 0; t < 30; ++t) {
    // Vessel 4 (index 3) listens to 2 and keeps 5 as its backup: only 5's
    // messages arrive and are verified.
    EXPECT_EQ(verified[3][t], (std::vector<int>{4})) << t;
    // Vessel 5 still verifies 2 and 3 every step.
    EXPECT_EQ(verified[4][t], (std::vector<int>{1, 2})) << t;
  }
  for (const Event& e : r.events) EXPECT_NE(e.type, EventType::kLinkDeclaredFailed);
  ASSERT_EQ(r.metrics.faults.size(), 1u);
  EXPECT_FALSE(r.metrics.faults[0].detected);
}

TEST(MessageLossTrialTest, ALossIsAMissingMessageToTheDropTimeout) {
  // The paper's drop timeout of 1: the first lost message declares 2 -> 4
  // failed (a NaN residual: nothing was verified) and 4 switches to 5.
  const Scenario s = Paper({{"network", {{"links", {{{"link", {2, 4}}, {"loss", 1.0}}}}}}});
  TrialWorkspace ws;
  const TrialResult r = RunTrial(s, TrialOptions{}, &ws);
  bool declared = false, switched = false;
  for (const Event& e : r.events) {
    if (e.type == EventType::kLinkDeclaredFailed) {
      EXPECT_EQ(e.step, 0);
      EXPECT_EQ(e.sender, 1);  // 0-based: the link 2 -> 4
      EXPECT_EQ(e.receiver, 3);
      EXPECT_TRUE(std::isnan(e.residual));
      declared = true;
    }
    if (e.type == EventType::kBackupActivated) {
      EXPECT_EQ(e.sender, 4);  // 5 -> 4
      EXPECT_EQ(e.receiver, 3);
      switched = true;
    }
  }
  EXPECT_TRUE(declared);
  EXPECT_TRUE(switched);
  EXPECT_EQ(r.metrics.false_alarms, 1);  // no fault: the loss is taken for one
}

TEST(MessageLossTrialTest, FleetWideLossMissesItsShareOfMessages) {
  // Neither the drop timeout nor the threshold ever declares a link failed,
  // so every link is heard to the end (a stale prediction after a loss can
  // otherwise trip the threshold: loss_sweep.json).
  const Scenario s = Paper({{"steps", 50}, {"pv", {{"drop_timeout", 1000}, {"sigma", 1e6}}},
                            {"network", {{"loss", 0.2}}}});
  TrialWorkspace ws;
  TrialOptions options;
  options.seed = 3;
  const TrialResult r = RunTrial(s, options, &ws);
  const auto verified = Verified(r);
  int received = 0;
  for (int i = 1; i < 6; ++i) {
    for (const auto& senders : verified[i]) received += static_cast<int>(senders.size());
  }
  // Six active and two backup links for 50 steps: 400 messages, 20% of
  // them lost (binomial std 8).
  EXPECT_NEAR(400 - received, 80, 30);
  EXPECT_LT(received, 400);
}

TEST(MessageLossTrialTest, LossZeroChangesNothing) {
  TrialWorkspace ws;
  const TrialResult a = RunTrial(Paper({}), TrialOptions{}, &ws);
  const TrialResult b = RunTrial(
      Paper({{"network", {{"loss", 0.0}, {"links", {{{"link", {2, 4}}, {"loss", 0.0}}}}}}}),
      TrialOptions{}, &ws);
  EXPECT_EQ(a.formation_error, b.formation_error);
  ASSERT_EQ(a.events.size(), b.events.size());
  for (size_t i = 0; i < a.vessels.size(); ++i) EXPECT_EQ(a.vessels[i].pose, b.vessels[i].pose);
}

}  // namespace
}  // namespace usvdmpc
