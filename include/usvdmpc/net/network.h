// Messages between vessels and the faults that corrupt them (SPEC §6.2-§6.3).
//
// Every sender and receiver here is a 0-based vessel index (model/vessel_id.h);
// the Scenario's 1-based fault links, fault agents and per-link network
// values are turned into indices where they are read, in network.cc.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "usvdmpc/model/scenario.h"
#include "usvdmpc/model/vessel_id.h"

namespace usvdmpc {

// What vessel j sends at step s: its pose z_j(s), its assumed trajectory
// z_j^a(k|s+1) for k = 0..Np (time s+1+k) and its estimate of the leader's
// reference position for step s+1.
// What the network's channel did to the messages of a trial (SPEC §15
// `network`; `metrics.network`).
struct NetworkCounts {
  long long messages = 0;  // handed to the channel: sent on a link not declared failed and not dropped by a fault
  long long lost = 0;      // of them, lost by `loss` or `burst`
  long long delayed = 0;   // of them, delivered with a delay of at least one step
  long long stale = 0;     // arrived after a later-sent one was accepted: discarded unverified
};

struct Message {
  int sent_step = -1;  // -1: the initial message accepted before step 0
  Eigen::Vector3d pose = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> assumed;
  Eigen::Vector2d reference = Eigen::Vector2d::Zero();
};

// Position that message m predicts for step t: its assumed trajectory
// advanced to t, extrapolated at the last segment's velocity beyond its end
// (a receiver keeps the last accepted message "advanced in time").
Eigen::Vector3d PredictedPose(const Message& m, int t);

// The message's assumed trajectory re-indexed for step t: out[k] is the
// pose it predicts for t + k, k = 0..np.
void AlignedTrajectory(const Message& m, int t, int np, std::vector<Eigen::Vector3d>* out);

// The message's reference estimate advanced to step t along the path, with
// `path_step` the reference displacement per step.
Eigen::Vector2d AdvancedReference(const Message& m, int t, const Eigen::Vector2d& path_step);

// The Gilbert-Elliott chain of one link (SPEC §15 `network.burst`): its state
// at step t comes from the state at t - 1 and the uniform draw of the stream
// (seed, trial, burst chain, link, t); the state at step 0 from the
// stationary law, P(bad) = p / (p + r). It is advanced over every step,
// whether or not a message is sent, so the state at t depends on (seed,
// trial, link, t) alone. Whether the message of step t is lost is a draw
// from (seed, trial, burst loss, link, t) at the loss probability of that
// state (never drawn at probability 0 or 1).
class BurstChain {
 public:
  BurstChain() = default;
  // `link`: the link's key in the streams (LinkKey, src/net/channel.h).
  BurstChain(const BurstConfig& config, uint64_t seed, uint64_t trial, uint64_t link);
  // The state at step t >= 0 (fastest when t does not decrease).
  bool BadAt(int t);
  bool Lost(int t);

 private:
  BurstConfig c_;
  uint64_t seed_ = 0, trial_ = 0, link_ = 0;
  int step_ = -1;  // the step `bad_` is the state of; -1: none yet
  bool bad_ = false;
};

// The network of one trial. A message sent at step t on a link goes through
// the scenario's link and vessel faults first (DeliverMessage, as sent: a
// fault window is of send steps, and what a replay records does not depend
// on the channel), then the channel may lose it (MessageLost, then the
// link's BurstChain), and what is left arrives at step t + d (LatencyDraw),
// or, with `network.out_of_order: "hold"`, not before the messages sent
// before it on the link: at max(t + d, the previous message's arrival).
// Those steps are declared in src/net/channel.h (internal).
class Network {
 public:
  Network(const Scenario& scenario, uint64_t seed, uint64_t trial);
  // Hands the genuine message of step t on sender -> receiver (0-based) to
  // the channel.
  void Send(int sender, int receiver, int t, const Message& genuine);
  // The messages on sender -> receiver that arrive by step t and have not
  // arrived before, in the order they were sent; valid until the next call
  // for that link.
  const std::vector<Message>& Arrive(int sender, int receiver, int t);
  // The first step at which a message can arrive on the link: its least
  // latency. Before it nothing is due, so nothing is missing.
  int FirstDue(int sender, int receiver) const;
  const NetworkCounts& counts() const { return counts_; }

 private:
  struct InFlight {
    int arrival = 0;
    Message message;
  };
  struct Channel {
    bool ready = false;
    LatencyConfig latency;
    bool bursts = false;
    BurstChain burst;
    std::vector<InFlight> in_flight;  // in send order
    int last_arrival = 0;             // of the last message sent (`hold` keeps arrivals in order)
    std::vector<Message> arrived;
  };
  Channel& ChannelOf(int sender, int receiver);

  const Scenario& s_;
  uint64_t seed_, trial_;
  int n_ = 0;
  std::vector<std::optional<Message>> replay_store_;
  std::vector<Channel> channels_;  // n x n, by sender n + receiver
  NetworkCounts counts_;
};

}  // namespace usvdmpc
