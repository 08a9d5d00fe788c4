// Network conditions (SPEC §15 `network`, experiments/README.md "Network
// conditions"): latency in whole steps, fixed or uniform, with messages
// verified against the step they were sent at and applied in send order;
// Gilbert-Elliott burst loss; the channel's counts; and the defaults, latency
// 0 and a burst chain with p = 0 changing nothing.
#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include <gtest/gtest.h>

#include "usvdmpc/net/network.h"
#include "net/channel.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"
#include "usvdmpc/mc/summary.h"
#include "usvdmpc/mc/sweep.h"
#include "usvdmpc/mc/sweep_runner.h"
#include "support/function_hooks.h"

namespace usvdmpc {
namespace {

Scenario Paper(nlohmann::json doc) {
  if (!doc.contains("steps")) doc["steps"] = 30;
  return ScenarioFromJson(doc, "test");
}

TrialResult RunTrialOf(const Scenario& s, uint64_t seed = 0, uint64_t trial = 0) {
  TrialWorkspace ws;
  TrialOptions options;
  options.seed = seed;
  options.trial_index = trial;
  return RunTrial(s, options, &ws);
}

int Declarations(const TrialResult& r) {
  return static_cast<int>(std::count_if(r.events.begin(), r.events.end(), [](const Event& e) {
    return e.type == EventType::kLinkDeclaredFailed;
  }));
}

void ExpectSameTrial(const TrialResult& a, const TrialResult& b) {
  EXPECT_EQ(a.formation_error, b.formation_error);
  ASSERT_EQ(a.events.size(), b.events.size());
  for (size_t k = 0; k < a.events.size(); ++k) {
    EXPECT_EQ(a.events[k].type, b.events[k].type);
    EXPECT_EQ(a.events[k].step, b.events[k].step);
  }
  ASSERT_EQ(a.vessels.size(), b.vessels.size());
  for (size_t i = 0; i < a.vessels.size(); ++i) {
    EXPECT_EQ(a.vessels[i].pose, b.vessels[i].pose);
    ASSERT_EQ(a.vessels[i].residuals.size(), b.vessels[i].residuals.size());
    for (size_t t = 0; t < a.vessels[i].residuals.size(); ++t) {
      ASSERT_EQ(a.vessels[i].residuals[t].size(), b.vessels[i].residuals[t].size());
      for (size_t k = 0; k < a.vessels[i].residuals[t].size(); ++k) {
        EXPECT_EQ(a.vessels[i].residuals[t][k].r, b.vessels[i].residuals[t][k].r);
        EXPECT_EQ(a.vessels[i].residuals[t][k].sent_step, b.vessels[i].residuals[t][k].sent_step);
      }
    }
  }
}

// ---------------------------------------------------------------------------
// The draws.

TEST(LinkKeyTest, AnIndexLinkKeysTheStreamsByItsOneBasedIds) {
  // The network counts vessels from 0; SPEC's streams key a link by its ids
  // from 1: the index link 1 -> 3 is the link 2 -> 4, 2 << 16 | 4.
  EXPECT_EQ(LinkKey(1, 3), (uint64_t{2} << 16) | 4u);
  EXPECT_EQ(LinkKey(0, 1), (uint64_t{1} << 16) | 2u);
  EXPECT_NE(LinkKey(0, 1), LinkKey(1, 0));
}

TEST(LatencyDrawTest, FixedIsExactAndUniformCoversItsRangeEvenly) {
  for (int t = 0; t < 100; ++t) EXPECT_EQ(LatencyDraw({3, 3}, 1, 2, LinkKey(1, 2), t), 3);
  std::map<int, int> seen;
  const int n = 20000;
  for (int t = 0; t < n; ++t) {
    const int d = LatencyDraw({1, 4}, 5, 0, LinkKey(2, 4), t);
    ASSERT_GE(d, 1);
    ASSERT_LE(d, 4);
    ++seen[d];
    EXPECT_EQ(d, LatencyDraw({1, 4}, 5, 0, LinkKey(2, 4), t));  // the key alone
  }
  // 5,000 expected per value, binomial std 61.
  for (int d = 1; d <= 4; ++d) EXPECT_NEAR(seen[d], n / 4, 300) << d;
}

TEST(BurstChainTest, PZeroNeverLeavesTheGoodState) {
  BurstChain chain({0.0, 0.3, 0.0, 1.0}, 7, 1, LinkKey(1, 2));
  for (int t = 0; t < 5000; ++t) {
    EXPECT_FALSE(chain.BadAt(t));
    EXPECT_FALSE(chain.Lost(t));
  }
}

// Runs of consecutive lost messages of one chain over `steps` steps.
std::vector<int> LossRuns(BurstChain* chain, int steps, int* lost) {
  std::vector<int> runs;
  int run = 0;
  *lost = 0;
  for (int t = 0; t < steps; ++t) {
    if (chain->Lost(t)) {
      ++run;
      ++*lost;
    } else if (run > 0) {
      runs.push_back(run);
      run = 0;
    }
  }
  return runs;
}

TEST(BurstChainTest, BurstsLastOneOverRStepsAndTheRateIsStationary) {
  // loss_bad = 1, loss_good = 0: a run of losses is a stay in the bad state,
  // geometric with mean 1 / r; the loss rate is p / (p + r).
  for (const auto& [p, r] : {std::pair{0.05, 0.25}, std::pair{0.1, 0.5}, std::pair{0.02, 0.1}}) {
    long long lost_total = 0, steps_total = 0;
    std::vector<int> runs;
    for (uint64_t trial = 0; trial < 20; ++trial) {
      BurstChain chain({p, r, 0.0, 1.0}, 11, trial, LinkKey(2, 4));
      int lost = 0;
      const std::vector<int> more = LossRuns(&chain, 10000, &lost);
      runs.insert(runs.end(), more.begin(), more.end());
      lost_total += lost;
      steps_total += 10000;
    }
    double mean = 0.0;
    for (int x : runs) mean += x;
    mean /= static_cast<double>(runs.size());
    // Geometric run lengths: std sqrt(1 - r) / r per run, over thousands of
    // runs the mean is within a few percent; 5% is over four standard errors.
    const double se = std::sqrt(1.0 - r) / r / std::sqrt(static_cast<double>(runs.size()));
    EXPECT_NEAR(mean, 1.0 / r, std::max(0.05 / r, 4.0 * se)) << p << " " << r;
    EXPECT_NEAR(static_cast<double>(lost_total) / static_cast<double>(steps_total), p / (p + r),
                0.1 * p / (p + r))
        << p << " " << r;
  }
}

TEST(BurstChainTest, TheStateAtAStepDependsOnTheKeyAloneInAnyOrder) {
  BurstChain forward({0.1, 0.3, 0.05, 0.9}, 3, 4, LinkKey(3, 6));
  std::vector<bool> bad, lost;
  for (int t = 0; t < 300; ++t) {
    bad.push_back(forward.BadAt(t));
    lost.push_back(forward.Lost(t));
  }
  BurstChain jumping({0.1, 0.3, 0.05, 0.9}, 3, 4, LinkKey(3, 6));
  for (int t : {250, 17, 299, 0, 120}) {
    EXPECT_EQ(jumping.BadAt(t), bad[t]) << t;
    EXPECT_EQ(jumping.Lost(t), lost[t]) << t;
  }
  // Another trial or link is another chain.
  BurstChain other({0.1, 0.3, 0.05, 0.9}, 3, 5, LinkKey(3, 6));
  int differ = 0;
  for (int t = 0; t < 300; ++t) differ += other.BadAt(t) != bad[t] ? 1 : 0;
  EXPECT_GT(differ, 20);
}

// ---------------------------------------------------------------------------
// The channel.

Message Sent(int t) {
  Message m;
  m.sent_step = t;
  m.pose = Eigen::Vector3d(t, 0.0, 0.0);
  m.assumed.assign(6, Eigen::Vector3d(t + 1.0, 0.0, 0.0));
  return m;
}

TEST(NetworkChannelTest, AFixedLatencyDelaysEveryMessageByItsSteps) {
  const Scenario s = Paper({{"network", {{"latency", {{"fixed", 2}}}}}});
  Network network(s, 1, 0);
  EXPECT_EQ(network.FirstDue(1, 3), 2);  // 0-based: the link 2 -> 4
  for (int t = 0; t < 10; ++t) {
    network.Send(1, 3, t, Sent(t));
    const std::vector<Message>& arrived = network.Arrive(1, 3, t);
    if (t < 2) {
      EXPECT_TRUE(arrived.empty()) << t;
    } else {
      ASSERT_EQ(arrived.size(), 1u) << t;
      EXPECT_EQ(arrived[0].sent_step, t - 2);
    }
  }
  EXPECT_EQ(network.counts().messages, 10);
  EXPECT_EQ(network.counts().delayed, 10);
  EXPECT_EQ(network.counts().lost, 0);
}

TEST(NetworkChannelTest, RandomLatencyDeliversWhatArrivesInSendOrder) {
  const Scenario s = Paper({{"network", {{"latency", {{"min", 0}, {"max", 4}}}}}});
  Network network(s, 2, 3);
  std::vector<int> received;
  int together = 0;
  for (int t = 0; t < 400; ++t) {
    network.Send(0, 1, t, Sent(t));
    const std::vector<Message>& arrived = network.Arrive(0, 1, t);
    for (size_t k = 1; k < arrived.size(); ++k) {
      EXPECT_LT(arrived[k - 1].sent_step, arrived[k].sent_step) << t;
    }
    for (const Message& m : arrived) {
      EXPECT_LE(m.sent_step, t);
      EXPECT_GE(m.sent_step, t - 4);
      received.push_back(m.sent_step);
    }
    together += arrived.size() > 1 ? 1 : 0;
  }
  // Every message arrives once, the last few still in flight.
  std::vector<int> sorted = received;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end());
  EXPECT_GE(received.size(), 396u);
  EXPECT_NE(sorted, received);  // some later-sent messages overtook older ones
  EXPECT_GT(together, 0);       // and some steps brought several
}

// ---------------------------------------------------------------------------
// Trials.

TEST(NetworkConditionsTrialTest, LatencyZeroAndBurstWithPZeroChangeNothing) {
  const TrialResult base = RunTrialOf(Paper({}));
  EXPECT_FALSE(base.metrics.network.has_value());
  for (const nlohmann::json& network :
       {nlohmann::json{{"latency", {{"fixed", 0}}}},
        nlohmann::json{{"latency", {{"min", 0}, {"max", 0}}}},
        nlohmann::json{{"burst", {{"p", 0.0}, {"r", 0.3}}}},
        nlohmann::json{{"links", {{{"link", {2, 4}}, {"latency", {{"fixed", 0}}},
                                   {"burst", {{"p", 0.0}}}}}}}}) {
    const Scenario s = Paper({{"network", network}});
    EXPECT_FALSE(s.network.Active()) << network.dump();
    const TrialResult r = RunTrialOf(s);
    ExpectSameTrial(base, r);
    EXPECT_FALSE(r.metrics.network.has_value());
  }
}

TEST(NetworkConditionsTrialTest, ADelayedMessageIsVerifiedAgainstItsSendStep) {
  // Fault-free, kinematic plant: what a sender's last message predicted for
  // step s is where it is at s, so every residual is ~0 with latency 0, and
  // must be ~0 with a latency of 2 too, when each message (sent at s,
  // arriving at s + 2) is compared with the prediction for s, not s + 2.
  const TrialResult zero = RunTrialOf(Paper({{"steps", 50}}));
  const TrialResult late = RunTrialOf(Paper({{"steps", 50}, {"network", {{"latency", {{"fixed", 2}}}}}}));
  double max_zero = 0.0, max_late = 0.0;
  int verified = 0;
  for (size_t i = 0; i < late.vessels.size(); ++i) {
    for (const auto& step : zero.vessels[i].residuals) {
      for (const ResidualRecord& rr : step) max_zero = std::max(max_zero, rr.r);
    }
    for (size_t t = 0; t < late.vessels[i].residuals.size(); ++t) {
      if (t < 2) {
        EXPECT_TRUE(late.vessels[i].residuals[t].empty()) << i << " " << t;
      }
      for (const ResidualRecord& rr : late.vessels[i].residuals[t]) {
        EXPECT_EQ(rr.sent_step, static_cast<int>(t) - 2);
        max_late = std::max(max_late, rr.r);
        ++verified;
      }
    }
  }
  EXPECT_LT(max_zero, 1e-9);
  EXPECT_LT(max_late, 1e-9);
  // Eight links (six active, two backups) for steps 2..49.
  EXPECT_EQ(verified, 8 * 48);
  // Nothing is missing before the first message is due, nothing is taken
  // for an attack at the paper's sigma.
  EXPECT_EQ(Declarations(late), 0);
  EXPECT_EQ(late.metrics.false_alarms, 0);
  ASSERT_TRUE(late.metrics.network.has_value());
  EXPECT_EQ(late.metrics.network->messages, 8 * 50);
  EXPECT_EQ(late.metrics.network->delayed, 8 * 50);
  EXPECT_EQ(late.metrics.network->lost, 0);
  EXPECT_EQ(late.metrics.network->stale, 0);
}

TEST(NetworkConditionsTrialTest, TheUpperLayerAlignsADelayedTrajectoryByItsSendStep) {
  // The leader's z^a(.|s) (its problem's z_assumed at s) is what it sent at
  // s - 1. With latency d, vessel 2 plans at t with the leader's message of
  // t - 1 - d, whose entry k + d is the pose it predicts for t + k.
  const int d = 2, np = 5;
  const Scenario s = Paper({{"network", {{"latency", {{"fixed", d}}}}}});
  std::map<int, std::vector<Eigen::Vector3d>> leader_assumed;
  std::map<int, std::vector<Eigen::Vector3d>> neighbour;
  FunctionHooks observe;
  observe.upper = [&](int vessel, int t, const UpperLayerProblem& p) {
    if (vessel == 0) leader_assumed[t] = p.z_assumed;
    if (vessel == 1) {
      ASSERT_EQ(p.neighbours.size(), 1u);
      neighbour[t] = p.neighbours[0].trajectory;
    }
  };
  TrialWorkspace ws;
  TrialOptions options;
  options.hooks = &observe;
  RunTrial(s, options, &ws);
  int checked = 0;
  for (int t = d + 1; t < 30; ++t) {
    const std::vector<Eigen::Vector3d>& sent = leader_assumed.at(t - d);  // sent at t - 1 - d
    for (int k = 0; k + d <= np; ++k) {
      EXPECT_EQ(neighbour.at(t)[k], sent[k + d]) << t << " " << k;
      ++checked;
    }
    // Beyond the message's horizon: extrapolated at its last segment's velocity.
    const Eigen::Vector3d velocity = sent[np] - sent[np - 1];
    EXPECT_NEAR((neighbour.at(t)[np] - (sent[np] + d * velocity)).norm(), 0.0, 1e-12) << t;
  }
  EXPECT_GT(checked, 0);
}

TEST(NetworkConditionsTrialTest, APerLinkLatencyDelaysThatLinkAlone) {
  // 2 -> 4 three steps late, every other link on time: vessel 4 hears 5 at
  // once and 2 from step 3 on, with nothing counted missing before.
  const Scenario s = Paper({{"network", {{"links", {{{"link", {2, 4}},
                                                     {"latency", {{"fixed", 3}}}}}}}}});
  const TrialResult r = RunTrialOf(s);
  EXPECT_EQ(Declarations(r), 0);
  const VesselTrace& v4 = r.vessels[3];
  for (size_t t = 0; t < v4.residuals.size(); ++t) {
    std::map<int, int> sent;
    for (const ResidualRecord& rr : v4.residuals[t]) sent[rr.sender] = rr.sent_step;
    // Senders are 0-based: 4 is vessel 5, 1 is vessel 2.
    EXPECT_EQ(sent.at(4), static_cast<int>(t)) << t;
    if (t < 3) {
      EXPECT_EQ(sent.count(1), 0u) << t;
    } else {
      EXPECT_EQ(sent.at(1), static_cast<int>(t) - 3) << t;
    }
  }
  ASSERT_TRUE(r.metrics.network.has_value());
  EXPECT_EQ(r.metrics.network->delayed, 30);  // 2 -> 4's 30 messages
}

TEST(NetworkConditionsTrialTest, ALateFaultyMessageIsCaughtWhenItArrives) {
  // The paper's 2 -> 4 bias from step 17, latency 3: the first corrupted
  // message arrives at 20 and is verified against the prediction for 17,
  // with the bias's 1.0 L as its residual.
  const Scenario s = Paper({{"network", {{"latency", {{"fixed", 3}}}}},
                            {"faults",
                             {{{"type", "bias"}, {"link", {2, 4}}, {"start", 17}, {"end", 30},
                               {"magnitude", 1.0}, {"direction", 1.5707963267948966}}}}});
  const TrialResult r = RunTrialOf(s);
  int declared = 0;
  for (const Event& e : r.events) {
    if (e.type != EventType::kLinkDeclaredFailed) continue;
    ++declared;
    EXPECT_EQ(e.step, 20);
    EXPECT_EQ(e.sender, 1);  // 0-based: the link 2 -> 4
    EXPECT_EQ(e.receiver, 3);
    EXPECT_NEAR(e.residual, 1.0, 1e-6);
  }
  EXPECT_EQ(declared, 1);
  ASSERT_EQ(r.metrics.faults.size(), 1u);
  EXPECT_TRUE(r.metrics.faults[0].detected);
  EXPECT_EQ(r.metrics.faults[0].detection_delay, 3);
}

TEST(NetworkConditionsTrialTest, RandomLatencyIsAppliedInSendOrderAndOldMessagesAreDropped) {
  // Jitter of 0-3 steps; neither the drop timeout nor sigma declares
  // anything, so every link is heard to the end.
  const Scenario s = Paper({{"steps", 60},
                            {"pv", {{"drop_timeout", 1000}, {"sigma", 1e6}}},
                            {"network", {{"latency", {{"min", 0}, {"max", 3}}}}}});
  const TrialResult r = RunTrialOf(s, 5);
  int verified = 0;
  for (const VesselTrace& v : r.vessels) {
    std::map<int, int> last;  // sender -> last verified send step
    for (size_t t = 0; t < v.residuals.size(); ++t) {
      for (const ResidualRecord& rr : v.residuals[t]) {
        EXPECT_LE(rr.sent_step, static_cast<int>(t));
        EXPECT_GE(rr.sent_step, static_cast<int>(t) - 3);
        if (last.count(rr.sender)) {
          EXPECT_GT(rr.sent_step, last[rr.sender]) << t;
        }
        last[rr.sender] = rr.sent_step;
        ++verified;
      }
    }
  }
  ASSERT_TRUE(r.metrics.network.has_value());
  const NetworkCounts& c = *r.metrics.network;
  EXPECT_EQ(c.messages, 8 * 60);
  EXPECT_EQ(c.lost, 0);
  EXPECT_GT(c.stale, 0);
  // 3 of 4 messages delayed, about 360 (binomial std 9.5).
  EXPECT_NEAR(static_cast<double>(c.delayed), 360.0, 50.0);
  // Each message was verified, discarded as stale, or is still in flight at
  // the end (at most 3 per link).
  EXPECT_LE(verified + c.stale, c.messages);
  EXPECT_GE(verified + c.stale, c.messages - 8 * 3);
  EXPECT_EQ(Declarations(r), 0);
}

TEST(NetworkConditionsTrialTest, HoldingOutOfOrderMessagesLeavesNoGapToTakeForAnAttack) {
  // Jitter 0-2 with a drop timeout of 3: discarding overtaken messages
  // leaves gaps in the accepted sequence, and early in the trial the
  // message after a gap is off the older prediction by more than sigma;
  // holding them keeps every message, each verified against its
  // predecessor, so every residual is ~0.
  const nlohmann::json jitter = {{"min", 0}, {"max", 2}};
  int discard_declared = 0;
  for (uint64_t seed = 0; seed < 5; ++seed) {
    const TrialResult discard = RunTrialOf(
        Paper({{"pv", {{"drop_timeout", 3}}}, {"network", {{"latency", jitter}}}}), seed);
    discard_declared += Declarations(discard);
    const TrialResult hold = RunTrialOf(
        Paper({{"pv", {{"drop_timeout", 3}}},
               {"network", {{"latency", jitter}, {"out_of_order", "hold"}}}}),
        seed);
    EXPECT_EQ(Declarations(hold), 0) << seed;
    ASSERT_TRUE(hold.metrics.network.has_value());
    EXPECT_EQ(hold.metrics.network->stale, 0);
    double max_r = 0.0;
    for (const VesselTrace& v : hold.vessels) {
      std::map<int, int> last;
      for (const auto& step : v.residuals) {
        for (const ResidualRecord& rr : step) {
          max_r = std::max(max_r, rr.r);
          if (last.count(rr.sender)) {
            EXPECT_EQ(rr.sent_step, last[rr.sender] + 1);  // every message, in order
          }
          last[rr.sender] = rr.sent_step;
        }
      }
    }
    EXPECT_LT(max_r, 1e-9) << seed;
  }
  EXPECT_GT(discard_declared, 0);
}

TEST(NetworkConditionsTrialTest, HoldWithoutLatencyChangesNothing) {
  ExpectSameTrial(RunTrialOf(Paper({})), RunTrialOf(Paper({{"network", {{"out_of_order", "hold"}}}})));
}

TEST(NetworkConditionsTrialTest, JitterBeyondTheDropTimeoutIsTakenForADrop) {
  // With latency 0-2 a link can go two steps without a new message; the
  // paper's timeout of 1 declares it failed (a null residual), a timeout of
  // max - min + 1 = 3 never does.
  const nlohmann::json latency = {{"min", 0}, {"max", 2}};
  const TrialResult strict = RunTrialOf(Paper({{"network", {{"latency", latency}}}}), 1);
  int timeouts = 0;
  for (const Event& e : strict.events) {
    if (e.type == EventType::kLinkDeclaredFailed && std::isnan(e.residual)) ++timeouts;
  }
  EXPECT_GT(timeouts, 0);
  const TrialResult patient = RunTrialOf(
      Paper({{"pv", {{"drop_timeout", 3}, {"sigma", 1e6}}}, {"network", {{"latency", latency}}}}),
      1);
  EXPECT_EQ(Declarations(patient), 0);
}

TEST(NetworkConditionsTrialTest, BurstLossOnALinkLosesWhatItsChainSays) {
  const Scenario s = Paper({{"steps", 50},
                            {"pv", {{"drop_timeout", 1000}, {"sigma", 1e6}}},
                            {"network",
                             {{"links", {{{"link", {2, 4}},
                                          {"burst", {{"p", 0.2}, {"r", 0.3}}}}}}}}});
  const uint64_t seed = 9, trial = 2;
  const TrialResult r = RunTrialOf(s, seed, trial);
  // The scenario's link 2 -> 4 (1-based) is the network's 1 -> 3.
  BurstChain chain(s.network.BurstOn(2, 4), seed, trial, LinkKey(1, 3));
  std::vector<int> expected;
  for (int t = 0; t < 50; ++t) {
    if (!chain.Lost(t)) expected.push_back(t);
  }
  std::vector<int> heard;
  for (size_t t = 0; t < r.vessels[3].residuals.size(); ++t) {
    for (const ResidualRecord& rr : r.vessels[3].residuals[t]) {
      if (rr.sender == 1) heard.push_back(rr.sent_step);
    }
  }
  EXPECT_EQ(heard, expected);
  ASSERT_TRUE(r.metrics.network.has_value());
  EXPECT_EQ(r.metrics.network->lost, 50 - static_cast<long long>(expected.size()));
  EXPECT_GT(r.metrics.network->lost, 0);
  // Only 2 -> 4 has bursts.
  EXPECT_EQ(r.metrics.network->messages, 8 * 50);
}

TEST(NetworkConditionsTrialTest, TheSameSeedGivesTheSameTrial) {
  const Scenario s = Paper({{"network",
                             {{"loss", 0.05},
                              {"latency", {{"min", 0}, {"max", 2}}},
                              {"burst", {{"p", 0.05}, {"r", 0.5}}}}},
                            {"pv", {{"drop_timeout", 3}}}});
  const TrialResult a = RunTrialOf(s, 4, 1), b = RunTrialOf(s, 4, 1), c = RunTrialOf(s, 4, 2);
  ExpectSameTrial(a, b);
  ASSERT_TRUE(a.metrics.network && b.metrics.network && c.metrics.network);
  EXPECT_EQ(a.metrics.network->lost, b.metrics.network->lost);
  EXPECT_EQ(a.metrics.network->delayed, b.metrics.network->delayed);
  EXPECT_EQ(a.metrics.network->stale, b.metrics.network->stale);
  EXPECT_TRUE(a.metrics.network->lost != c.metrics.network->lost ||
              a.metrics.network->delayed != c.metrics.network->delayed ||
              a.formation_error != c.formation_error);
}

TEST(NetworkConditionsSweepTest, TheSummaryIsTheSameForAnyThreadCountAndOrder) {
  // Loss, bursts and jitter in every cell; the summary (meta and times
  // aside) and each cell's network counts do not depend on how the trials
  // were scheduled.
  const SweepSpec spec = SweepFromJson(nlohmann::ordered_json::parse(R"({
    "scenario": {"steps": 20, "pv": {"drop_timeout": 3}}, "seed": 77, "trials": 4,
    "grid": {"network.latency": [{"fixed": 1}, {"min": 0, "max": 2}],
             "network.burst.p": [0.0, 0.2], "network.loss": [0.05]}})"),
                                       "network_sweep.json", USVDMPC_SOURCE_DIR "/experiments");
  ValidateSweep(spec);
  const auto summary = [&](SweepRunOptions options) {
    const SweepResult r = RunSweep(spec, options);
    SweepRunInfo info;
    info.threads = r.threads;
    info.trials_run = r.trials_run;
    info.complete = r.complete;
    nlohmann::json out = SweepSummaryJson(spec, r.accumulators, r.stopped_by_rule, info);
    out.erase("meta");
    for (nlohmann::json& cell : out["cells"]) {
      cell.erase("solve_time_us");
      cell.erase("cpu_time_us");
      for (const char* layer : {"upper", "lower"}) cell["state"]["solver"][layer].erase("wall_us");
      cell["state"].erase("timing");
    }
    return out;
  };
  SweepRunOptions one, two, reversed;
  one.threads = 1;
  two.threads = 2;
  reversed.threads = 2;
  for (long long i = TotalTrials(spec); i-- > 0;) reversed.only.push_back(i);
  const nlohmann::json s1 = summary(one);
  EXPECT_EQ(s1.dump(), summary(two).dump());
  EXPECT_EQ(s1.dump(), summary(reversed).dump());
  ASSERT_EQ(s1["cells"].size(), 4u);
  for (const nlohmann::json& cell : s1["cells"]) {
    ASSERT_TRUE(cell.contains("network")) << cell["params"].dump();
    EXPECT_EQ(cell["network"]["trials"], 4);
    EXPECT_GT(cell["network"]["lost"].get<long long>(), 0);
  }
}

// ---------------------------------------------------------------------------
// The keys.

TEST(NetworkConditionsKeysTest, ParseResolveAndInherit) {
  const Scenario s = Paper({{"network",
                             {{"latency", {{"fixed", 2}}},
                              {"burst", {{"p", 0.1}, {"r", 0.4}}},
                              {"links",
                               {{{"link", {2, 4}}, {"latency", {{"min", 1}, {"max", 3}}}},
                                {{"link", {1, 2}}, {"loss", 0.2}},
                                {{"link", {5, 4}}, {"burst", {{"p", 0.3}, {"loss_bad", 0.5}}}}}}}}});
  EXPECT_EQ(s.network.LatencyOn(1, 3), (LatencyConfig{2, 2}));
  EXPECT_EQ(s.network.LatencyOn(2, 4), (LatencyConfig{1, 3}));
  EXPECT_EQ(s.network.LatencyOn(1, 2), (LatencyConfig{2, 2}));  // inherited
  EXPECT_DOUBLE_EQ(s.network.LossOn(1, 2), 0.2);
  EXPECT_DOUBLE_EQ(s.network.LossOn(2, 4), 0.0);
  EXPECT_EQ(s.network.BurstOn(2, 4), (BurstConfig{0.1, 0.4, 0.0, 1.0}));
  // A link's burst object replaces the fleet-wide one, its omitted keys at
  // their defaults.
  EXPECT_EQ(s.network.BurstOn(5, 4), (BurstConfig{0.3, 1.0, 0.0, 0.5}));
  EXPECT_TRUE(s.network.Active());
  // The resolved document reads back as the same scenario.
  const nlohmann::json resolved = ScenarioToJson(s);
  EXPECT_EQ(resolved["network"]["latency"], (nlohmann::json{{"min", 2}, {"max", 2}}));
  EXPECT_FALSE(resolved["network"]["links"][0].contains("loss"));
  const Scenario again = ScenarioFromJson(resolved, "resolved");
  EXPECT_EQ(ScenarioToJson(again), resolved);
  // The defaults write neither latency nor burst, as before they existed.
  const nlohmann::json defaults = ScenarioToJson(Scenario{});
  EXPECT_EQ(defaults["network"], (nlohmann::json{{"loss", 0.0}, {"links", nlohmann::json::array()}}));
}

TEST(NetworkConditionsKeysTest, BadValuesAreNamedByTheirPath) {
  const std::vector<std::pair<nlohmann::json, std::string>> cases = {
      {{{"latency", {{"fixed", -1}}}}, "network.latency.fixed"},
      {{{"latency", {{"fixed", 1.5}}}}, "network.latency.fixed"},
      {{{"latency", {{"fixed", 1001}}}}, "network.latency.fixed"},
      {{{"latency", {{"fixed", "2"}}}}, "network.latency.fixed"},
      {{{"latency", {{"fixed", 2}, {"max", 3}}}}, "network.latency.max"},
      {{{"latency", {{"min", 3}, {"max", 2}}}}, "network.latency.max"},
      {{{"latency", {{"min", 3}}}}, "network.latency.max"},
      {{{"latency", {{"mean", 3}}}}, "network.latency.mean"},
      {{{"latency", 2}}, "network.latency"},
      {{{"burst", {{"p", 1.5}}}}, "network.burst.p"},
      {{{"burst", {{"r", -0.1}}}}, "network.burst.r"},
      {{{"burst", {{"loss_bad", 2}}}}, "network.burst.loss_bad"},
      {{{"burst", {{"loss_good", true}}}}, "network.burst.loss_good"},
      {{{"burst", {{"q", 0.1}}}}, "network.burst.q"},
      {{{"links", {{{"link", {2, 4}}, {"latency", {{"min", -1}}}}}}}, "network.links[0].latency.min"},
      {{{"links", {{{"link", {2, 4}}, {"burst", {{"p", 2}}}}}}}, "network.links[0].burst.p"},
      {{{"links", {{{"link", {2, 4}}}}}}, "network.links[0].loss"},
      {{{"jitter", 1}}, "network.jitter"},
      {{{"out_of_order", "keep"}}, "network.out_of_order"},
      {{{"out_of_order", 1}}, "network.out_of_order"},
  };
  for (const auto& [network, path] : cases) {
    try {
      ScenarioFromJson(nlohmann::json{{"network", network}}, "t");
      ADD_FAILURE() << "accepted " << network.dump();
    } catch (const InputError& e) {
      EXPECT_EQ(e.json_path(), path) << network.dump() << ": " << e.what();
    }
  }
}

TEST(NetworkConditionsKeysTest, EveryKeyIsASweepPath) {
  std::string why;
  for (const char* path :
       {"network.latency", "network.latency.fixed", "network.latency.min", "network.latency.max",
        "network.burst", "network.burst.p", "network.burst.r", "network.burst.loss_good",
        "network.burst.loss_bad", "network.links[0].latency.fixed", "network.links[2].burst.r",
        "network.links[0].loss", "network.out_of_order"}) {
    EXPECT_TRUE(IsValidScenarioPath(path, &why)) << path << ": " << why;
  }
  for (const char* path : {"network.latency.mean", "network.burst.q", "network.links[0].jitter"}) {
    EXPECT_FALSE(IsValidScenarioPath(path, &why)) << path;
  }
  // Set on a file that has no network key at all.
  nlohmann::json doc = nlohmann::json::object();
  SetScenarioPath(&doc, "network.latency.fixed", 3, "t");
  SetScenarioPath(&doc, "network.burst.p", 0.1, "t");
  const Scenario s = ScenarioFromJson(doc, "t");
  EXPECT_EQ(s.network.latency, (LatencyConfig{3, 3}));
  EXPECT_EQ(s.network.burst, (BurstConfig{0.1, 1.0, 0.0, 1.0}));
}

}  // namespace
}  // namespace usvdmpc
