#include "usvdmpc/net/network.h"

#include <algorithm>

#include "usvdmpc/base/geometry.h"
#include "usvdmpc/base/rng.h"
#include "net/channel.h"

namespace usvdmpc {

Eigen::Vector3d PredictedPose(const Message& m, int t) {
  // assumed[k] is the pose for step sent_step + 1 + k.
  const int k = t - (m.sent_step + 1);
  const int last = static_cast<int>(m.assumed.size()) - 1;
  if (k <= 0) return m.assumed.front();
  if (k <= last) return m.assumed[k];
  const Eigen::Vector3d velocity =
      last >= 1 ? Eigen::Vector3d(m.assumed[last] - m.assumed[last - 1])
                : Eigen::Vector3d::Zero();
  return m.assumed[last] + static_cast<double>(k - last) * velocity;
}

void AlignedTrajectory(const Message& m, int t, int np, std::vector<Eigen::Vector3d>* out) {
  out->resize(np + 1);
  for (int k = 0; k <= np; ++k) (*out)[k] = PredictedPose(m, t + k);
}

Eigen::Vector2d AdvancedReference(const Message& m, int t, const Eigen::Vector2d& path_step) {
  return m.reference + static_cast<double>(t - (m.sent_step + 1)) * path_step;
}

namespace {

// True when fault f corrupts messages on sender -> receiver (0-based) at
// step t; f's link and agent are the scenario's 1-based ids.
bool FaultActiveOnLink(const FaultConfig& f, int sender, int receiver, int t) {
  if (t < f.start || t >= f.end) return false;
  if (IsLinkFault(f.type)) {
    return VesselIndex(f.link[0]) == sender && VesselIndex(f.link[1]) == receiver;
  }
  return f.type == FaultType::kCompromised && VesselIndex(f.agent) == sender;
}

void ShiftPositions(Message* m, const Eigen::Vector2d& shift) {
  m->pose.head<2>() += shift;
  for (Eigen::Vector3d& z : m->assumed) z.head<2>() += shift;
  m->reference += shift;
}

}  // namespace

std::optional<Message> DeliverMessage(const Scenario& s,
                                      int sender,
                                      int receiver,
                                      int t,
                                      const Message& genuine,
                                      uint64_t seed,
                                      uint64_t trial,
                                      std::vector<std::optional<Message>>* replay_store) {
  Message m = genuine;
  for (size_t fi = 0; fi < s.faults.size(); ++fi) {
    const FaultConfig& f = s.faults[fi];
    if (!FaultActiveOnLink(f, sender, receiver, t)) continue;
    switch (f.type) {
      case FaultType::kBias:
      case FaultType::kCompromised:
        ShiftPositions(&m, f.magnitude * UnitVector(f.direction));
        break;
      case FaultType::kRamp:
        ShiftPositions(&m, f.magnitude * static_cast<double>(t - f.start + 1) *
                               UnitVector(f.direction));
        break;
      case FaultType::kNoise: {
        Rng rng(seed, trial, StreamKind::kLinkNoise, fi, static_cast<uint64_t>(t));
        auto jitter = [&](auto& xy) {
          xy[0] += f.magnitude * rng.Normal();
          xy[1] += f.magnitude * rng.Normal();
        };
        jitter(m.pose);
        for (Eigen::Vector3d& z : m.assumed) jitter(z);
        jitter(m.reference);
        break;
      }
      case FaultType::kReplay:
        if (t == f.start || !(*replay_store)[fi]) {
          (*replay_store)[fi] = m;
        } else {
          // The stored message, delivered as if sent now.
          m = *(*replay_store)[fi];
          m.sent_step = t;
        }
        break;
      case FaultType::kDrop:
        return std::nullopt;
      case FaultType::kActuator:
        break;  // corrupts the vessel, not its messages
    }
  }
  return m;
}

Network::Network(const Scenario& scenario, uint64_t seed, uint64_t trial)
    : s_(scenario),
      seed_(seed),
      trial_(trial),
      n_(scenario.num_vessels()),
      replay_store_(scenario.faults.size()),
      channels_(static_cast<size_t>(n_) * static_cast<size_t>(n_)) {}

bool MessageLost(const NetworkConfig& network,
                 int sender,
                 int receiver,
                 int t,
                 uint64_t seed,
                 uint64_t trial) {
  const double p = network.LossOn(VesselId(sender), VesselId(receiver));
  if (p <= 0.0) return false;
  Rng rng(seed, trial, StreamKind::kMessageLoss, LinkKey(sender, receiver),
          static_cast<uint64_t>(t));
  return rng.Uniform() < p;
}

BurstChain::BurstChain(const BurstConfig& config, uint64_t seed, uint64_t trial, uint64_t link)
    : c_(config), seed_(seed), trial_(trial), link_(link) {}

bool BurstChain::BadAt(int t) {
  if (t < step_) step_ = -1;  // start over from step 0
  while (step_ < t) {
    ++step_;
    Rng rng(seed_, trial_, StreamKind::kBurstChain, link_, static_cast<uint64_t>(step_));
    const double u = rng.Uniform();
    if (step_ == 0) {
      const double total = c_.p + c_.r;
      bad_ = total > 0.0 && u < c_.p / total;
    } else {
      bad_ = bad_ ? !(u < c_.r) : u < c_.p;
    }
  }
  return bad_;
}

bool BurstChain::Lost(int t) {
  const double q = BadAt(t) ? c_.loss_bad : c_.loss_good;
  if (q <= 0.0) return false;
  if (q >= 1.0) return true;
  Rng rng(seed_, trial_, StreamKind::kBurstLoss, link_, static_cast<uint64_t>(t));
  return rng.Uniform() < q;
}

int LatencyDraw(const LatencyConfig& latency, uint64_t seed, uint64_t trial, uint64_t link, int t) {
  if (latency.max <= latency.min) return latency.min;
  Rng rng(seed, trial, StreamKind::kLatency, link, static_cast<uint64_t>(t));
  return static_cast<int>(rng.UniformInt(latency.min, latency.max));
}

Network::Channel& Network::ChannelOf(int sender, int receiver) {
  Channel& c = channels_[static_cast<size_t>(sender) * n_ + receiver];
  if (!c.ready) {
    c.ready = true;
    c.latency = s_.network.LatencyOn(VesselId(sender), VesselId(receiver));
    const BurstConfig burst = s_.network.BurstOn(VesselId(sender), VesselId(receiver));
    c.bursts = !burst.off();
    if (c.bursts) c.burst = BurstChain(burst, seed_, trial_, LinkKey(sender, receiver));
  }
  return c;
}

int Network::FirstDue(int sender, int receiver) const {
  return s_.network.LatencyOn(VesselId(sender), VesselId(receiver)).min;
}

void Network::Send(int sender, int receiver, int t, const Message& genuine) {
  // The faults first, so that what a replay records does not depend on the
  // channel; then the channel loses the message, corrupted or not, or
  // delays it.
  std::optional<Message> m =
      DeliverMessage(s_, sender, receiver, t, genuine, seed_, trial_, &replay_store_);
  if (!m) return;
  Channel& c = ChannelOf(sender, receiver);
  ++counts_.messages;
  if (MessageLost(s_.network, sender, receiver, t, seed_, trial_) ||
      (c.bursts && c.burst.Lost(t))) {
    ++counts_.lost;
    return;
  }
  int arrival = t + LatencyDraw(c.latency, seed_, trial_, LinkKey(sender, receiver), t);
  if (s_.network.out_of_order == OutOfOrder::kHold) arrival = std::max(arrival, c.last_arrival);
  c.last_arrival = arrival;
  if (arrival > t) ++counts_.delayed;
  c.in_flight.push_back({arrival, std::move(*m)});
}

const std::vector<Message>& Network::Arrive(int sender, int receiver, int t) {
  Channel& c = ChannelOf(sender, receiver);
  c.arrived.clear();
  size_t kept = 0;
  for (size_t k = 0; k < c.in_flight.size(); ++k) {
    if (c.in_flight[k].arrival <= t) {
      c.arrived.push_back(std::move(c.in_flight[k].message));
    } else {
      if (kept != k) c.in_flight[kept] = std::move(c.in_flight[k]);
      ++kept;
    }
  }
  c.in_flight.resize(kept);
  return c.arrived;
}

}  // namespace usvdmpc
