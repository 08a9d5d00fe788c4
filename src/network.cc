#include "usvdmpc/network.h"

#include <algorithm>

#include "usvdmpc/geometry.h"
#include "usvdmpc/rng.h"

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

bool FaultActiveOnLink(const FaultConfig& f, int sender, int receiver, int t) {
  if (t < f.start || t >= f.end) return false;
  if (IsLinkFault(f.type)) return f.link[0] == sender && f.link[1] == receiver;
  return f.type == FaultType::kCompromised && f.agent == sender;
}

namespace {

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
    : s_(scenario), seed_(seed), trial_(trial), replay_store_(scenario.faults.size()) {}

bool MessageLost(const NetworkConfig& network,
                 int sender,
                 int receiver,
                 int t,
                 uint64_t seed,
                 uint64_t trial) {
  const double p = network.LossOn(sender, receiver);
  if (p <= 0.0) return false;
  const uint64_t link = static_cast<uint64_t>(sender) << 16 | static_cast<uint64_t>(receiver);
  Rng rng(seed, trial, StreamKind::kMessageLoss, link, static_cast<uint64_t>(t));
  return rng.Uniform() < p;
}

std::optional<Message> Network::Deliver(int sender, int receiver, int t, const Message& genuine) {
  // The faults first, so that what a replay records does not depend on the
  // channel; then the channel loses the message, corrupted or not.
  std::optional<Message> m =
      DeliverMessage(s_, sender, receiver, t, genuine, seed_, trial_, &replay_store_);
  if (m && MessageLost(s_.network, sender, receiver, t, seed_, trial_)) return std::nullopt;
  return m;
}

}  // namespace usvdmpc
