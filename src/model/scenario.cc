#include "usvdmpc/model/scenario.h"

namespace usvdmpc {

// The strings below are the spellings of SPEC §15; the scenario reader (src/io/) parses enums
// by comparing against them, so they are the single source of truth.

const char* ToString(PlantMode p) {
  switch (p) {
    case PlantMode::kKinematic:
      return "kinematic";
    case PlantMode::kDynamic:
      return "dynamic";
  }
  return "unknown";
}

const char* ToString(Algorithm a) {
  switch (a) {
    case Algorithm::kDmpcPv:
      return "dmpc_pv";
    case Algorithm::kDmpcNoPv:
      return "dmpc_no_pv";
    case Algorithm::kDecentralized:
      return "decentralized";
  }
  return "unknown";
}

const char* ToString(UpperKinematics k) {
  switch (k) {
    case UpperKinematics::kNonlinear:
      return "nonlinear";
    case UpperKinematics::kFrozenHeading:
      return "frozen_heading";
  }
  return "unknown";
}

const char* ToString(LowerReference r) {
  switch (r) {
    case LowerReference::kFirst:
      return "first";
    case LowerReference::kPlan:
      return "plan";
  }
  return "unknown";
}

const char* ToString(SolverBackend b) {
  switch (b) {
    case SolverBackend::kCeres:
      return "ceres";
    case SolverBackend::kReference:
      return "reference";
  }
  return "unknown";
}

const char* ToString(InputReference r) {
  switch (r) {
    case InputReference::kSteadyState:
      return "steady_state";
    case InputReference::kClipped:
      return "clipped";
    case InputReference::kZero:
      return "zero";
  }
  return "unknown";
}

const char* ToString(ResidualComponents r) {
  switch (r) {
    case ResidualComponents::kXY:
      return "xy";
    case ResidualComponents::kY:
      return "y";
  }
  return "unknown";
}

const char* ToString(OutOfOrder o) {
  switch (o) {
    case OutOfOrder::kDiscard:
      return "discard";
    case OutOfOrder::kHold:
      return "hold";
  }
  return "unknown";
}

// The descriptors are indexed by kind: the enumerators count from 0 in the
// list's order.
static_assert([] {
  for (size_t i = 0; i < kDetectorCount; ++i) {
    if (static_cast<size_t>(kDetectorDescriptors[i].kind) != i) return false;
  }
  return true;
}());

const DetectorDescriptor& DescriptorOf(DetectorKind kind) {
  const auto i = static_cast<size_t>(kind);
  // An out-of-range value (a cast, not an enumerator) reads the first row,
  // as the switch it replaces fell back to the paper's threshold test.
  return kDetectorDescriptors[i < kDetectorCount ? i : 0];
}

std::optional<DetectorKind> DetectorKindFromName(std::string_view name) {
  for (const DetectorDescriptor& d : kDetectorDescriptors) {
    if (name == d.name) return d.kind;
  }
  return std::nullopt;
}

const char* ToString(DetectorKind d) {
  const auto i = static_cast<size_t>(d);
  return i < kDetectorCount ? kDetectorDescriptors[i].name : "unknown";
}

const char* ToString(FaultType f) {
  switch (f) {
    case FaultType::kBias:
      return "bias";
    case FaultType::kRamp:
      return "ramp";
    case FaultType::kNoise:
      return "noise";
    case FaultType::kReplay:
      return "replay";
    case FaultType::kDrop:
      return "drop";
    case FaultType::kActuator:
      return "actuator";
    case FaultType::kCompromised:
      return "compromised";
  }
  return "unknown";
}

bool IsLinkFault(FaultType f) {
  switch (f) {
    case FaultType::kBias:
    case FaultType::kRamp:
    case FaultType::kNoise:
    case FaultType::kReplay:
    case FaultType::kDrop:
      return true;
    case FaultType::kActuator:
    case FaultType::kCompromised:
      return false;
  }
  return false;
}

namespace {
bool AllZero(const std::array<double, 3>& a) { return a[0] == 0.0 && a[1] == 0.0 && a[2] == 0.0; }
}  // namespace

bool SensingConfig::exact_pose() const { return AllZero(pose_std) && AllZero(pose_bias); }
bool SensingConfig::exact_velocity() const {
  return AllZero(velocity_std) && AllZero(velocity_bias);
}

namespace {

const LinkNetworkConfig* FindLink(const std::vector<LinkNetworkConfig>& links, int sender,
                                  int receiver) {
  for (const LinkNetworkConfig& l : links) {
    if (l.link[0] == sender && l.link[1] == receiver) return &l;
  }
  return nullptr;
}

}  // namespace

double NetworkConfig::LossOn(int sender, int receiver) const {
  const LinkNetworkConfig* l = FindLink(links, sender, receiver);
  return l && l->loss ? *l->loss : loss;
}

LatencyConfig NetworkConfig::LatencyOn(int sender, int receiver) const {
  const LinkNetworkConfig* l = FindLink(links, sender, receiver);
  return l && l->latency ? *l->latency : latency;
}

BurstConfig NetworkConfig::BurstOn(int sender, int receiver) const {
  const LinkNetworkConfig* l = FindLink(links, sender, receiver);
  return l && l->burst ? *l->burst : burst;
}

bool NetworkConfig::Active() const {
  if (loss > 0.0 || !latency.zero() || !burst.off()) return true;
  for (const LinkNetworkConfig& l : links) {
    if ((l.loss && *l.loss > 0.0) || (l.latency && !l.latency->zero()) ||
        (l.burst && !l.burst->off())) {
      return true;
    }
  }
  return false;
}

int Scenario::ClassOf(int i) const {
  for (std::size_t k = 0; k < vessel_classes.size(); ++k) {
    for (int id : vessel_classes[k].ids) {
      if (id == i + 1) return static_cast<int>(k);
    }
  }
  return -1;
}

bool Scenario::HasFleetWideVessels() const {
  for (int i = 0; i < num_vessels(); ++i) {
    if (ClassOf(i) < 0) return true;
  }
  return false;
}

Scenario Scenario::ForClass(int k) const {
  Scenario out = *this;
  out.vessel_classes.clear();
  const VesselClassConfig& c = vessel_classes[static_cast<std::size_t>(k)];
  out.vessel = c.vessel;
  out.controller = c.controller;
  out.upper.input_min = c.upper_input_min;
  out.upper.input_max = c.upper_input_max;
  out.lower.input_min = c.lower_input_min;
  out.lower.input_max = c.lower_input_max;
  return out;
}

AlgorithmFeatures FeaturesOf(Algorithm a) {
  // SPEC §9: Algorithm 1 has every term and post-verification, Algorithm 3
  // drops the F term and verification, Algorithm 2 keeps only the tracking.
  AlgorithmFeatures features;
  switch (a) {
    case Algorithm::kDmpcPv:
      features.assumed_state_term = true;
      features.formation_term = true;
      features.post_verification = true;
      break;
    case Algorithm::kDmpcNoPv:
      features.formation_term = true;
      break;
    case Algorithm::kDecentralized:
      break;
  }
  return features;
}

}  // namespace usvdmpc
