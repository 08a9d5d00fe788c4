// Messages between vessels and the faults that corrupt them (SPEC §6.2-§6.3).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "usvdmpc/scenario.h"

namespace usvdmpc {

// What vessel j sends at step s: its pose z_j(s), its assumed trajectory
// z_j^a(k|s+1) for k = 0..Np (time s+1+k) and its estimate of the leader's
// reference position for step s+1.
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

// Corrupts a message on the link sender -> receiver (1-based) sent at step t
// according to the scenario's faults, in the order listed. Returns nullopt
// when the message is dropped. `replay_store[f]` keeps the genuine message of
// fault f's start step for `replay`. Noise draws come from the counter-based
// stream (seed, trial, link noise, fault, step), so they do not depend on
// what else was drawn.
std::optional<Message> DeliverMessage(const Scenario& scenario,
                                      int sender,
                                      int receiver,
                                      int t,
                                      const Message& genuine,
                                      uint64_t seed,
                                      uint64_t trial,
                                      std::vector<std::optional<Message>>* replay_store);

// True when fault f corrupts messages on sender -> receiver at step t.
bool FaultActiveOnLink(const FaultConfig& f, int sender, int receiver, int t);

// True when the message sent at step t on sender -> receiver (1-based) is
// lost (SPEC §15 `network`): a Bernoulli draw with the link's probability
// from the stream (seed, trial, message loss, sender << 16 | receiver, t),
// so whether it is lost depends on nothing else; never drawn when the
// probability is 0.
bool MessageLost(const NetworkConfig& network,
                 int sender,
                 int receiver,
                 int t,
                 uint64_t seed,
                 uint64_t trial);

// The network of one trial: delivers each sender's message to each receiver
// through the scenario's link and vessel faults (DeliverMessage), keeping
// what a replay fault recorded, and then loses it (MessageLost).
class Network {
 public:
  Network(const Scenario& scenario, uint64_t seed, uint64_t trial);
  // The message sent at step t on sender -> receiver (1-based), as it
  // arrives; nullopt when it is dropped or lost.
  std::optional<Message> Deliver(int sender, int receiver, int t, const Message& genuine);

 private:
  const Scenario& s_;
  uint64_t seed_, trial_;
  std::vector<std::optional<Message>> replay_store_;
};

}  // namespace usvdmpc
