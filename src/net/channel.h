// The steps of a message through the network of one trial (Network,
// usvdmpc/net/network.h): the faults, the loss draw, the latency draw and the
// link's key in the counter-based streams. Internal to the library: the
// network's tests check each step on its own.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "usvdmpc/model/scenario.h"
#include "usvdmpc/model/vessel_id.h"
#include "usvdmpc/net/network.h"

namespace usvdmpc {

// Corrupts a message on the link sender -> receiver (0-based) sent at step t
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

// True when the message sent at step t on sender -> receiver (0-based) is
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

// The key of link sender -> receiver (0-based) in the counter-based streams:
// the link's 1-based ids, id(sender) << 16 | id(receiver), so that a link's
// draws are those of SPEC's streams whichever way the code counts.
inline uint64_t LinkKey(int sender, int receiver) {
  return static_cast<uint64_t>(VesselId(sender)) << 16 |
         static_cast<uint64_t>(VesselId(receiver));
}

// The delay in steps of the message sent at step t on a link: the
// latency's min when min = max, else a uniform integer draw on [min, max]
// from the stream (seed, trial, latency, link, t).
int LatencyDraw(const LatencyConfig& latency, uint64_t seed, uint64_t trial, uint64_t link, int t);

}  // namespace usvdmpc
