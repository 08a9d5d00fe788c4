// The scenario: everything a trial needs, immutable after load (SPEC §15).
//
// Plain value types only. Loading, validation and the JSON mapping live in
// scenario_io.h; nothing here knows about files.
#pragma once

#include <array>
#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "usvdmpc/model/path.h"
#include "usvdmpc/model/solver_backend.h"

namespace usvdmpc {

enum class PlantMode { kKinematic, kDynamic };
enum class Algorithm { kDmpcPv, kDmpcNoPv, kDecentralized };
enum class UpperKinematics { kNonlinear, kFrozenHeading };
enum class LowerReference { kFirst, kPlan };
// The input the lower layer's cost pulls tau toward (SPEC §10 tau_eq).
enum class InputReference { kSteadyState, kClipped, kZero };
enum class ResidualComponents { kXY, kY };
// The detectors of post-verification (SPEC §8.2, §8.3), one row each: the
// enumerator, its name (`pv.detector`), its threshold's field in PvConfig
// (whose scenario path, "pv." and the field, is the key its ROC runs over)
// and what its test statistic is. The enum, the names both ways, the
// threshold keys and values come from this list; the detector itself is a
// class and a factory row in src/agent/detector.cc (a static_assert there
// wants one row per detector, in this order). A new detector: a row here and
// in USVDMPC_DETECTOR_PARAMETERS with its config in PvConfig, and its class
// in src/agent/detector.cc.
#define USVDMPC_DETECTORS(X)                                         \
  X(kThreshold, "threshold", sigma, "the residual r")                \
  X(kCusum, "cusum", cusum.threshold, "the CUSUM sum g")             \
  X(kWindow, "window", window.threshold, "the window's sum of r^2")
enum class DetectorKind {
#define USVDMPC_DETECTOR_ENUMERATOR(id, name, threshold, statistic) id,
  USVDMPC_DETECTORS(USVDMPC_DETECTOR_ENUMERATOR)
#undef USVDMPC_DETECTOR_ENUMERATOR
};
enum class FaultType { kBias, kRamp, kNoise, kReplay, kDrop, kActuator, kCompromised };
// What a link does with a message that would arrive before one sent earlier
// (network latency): deliver it, so that the older one arrives stale and
// is discarded unverified, or hold it until the older ones have arrived.
enum class OutOfOrder { kDiscard, kHold };

const char* ToString(PlantMode p);
const char* ToString(Algorithm a);
const char* ToString(UpperKinematics k);
const char* ToString(LowerReference r);
const char* ToString(InputReference r);
const char* ToString(ResidualComponents r);
const char* ToString(DetectorKind d);  // its name in USVDMPC_DETECTORS
const char* ToString(FaultType f);
const char* ToString(OutOfOrder o);

// True for fault types that target a link [sender, receiver]; false for those
// that target a vessel.
bool IsLinkFault(FaultType f);

// Which features of the upper-layer cost and the verification an algorithm
// uses (SPEC §9).
struct AlgorithmFeatures {
  bool assumed_state_term = false;  // F term: stay near own assumed trajectory
  bool formation_term = false;      // G term: agree with neighbours' plans
  bool post_verification = false;   // compensation, detection and switching
};
AlgorithmFeatures FeaturesOf(Algorithm a);

struct HorizonConfig {
  int np = 5;  // prediction horizon N_p (steps)
  int nc = 4;  // control horizon N_c (steps), move blocking beyond
};

struct UpperConfig {
  std::array<double, 3> Q{1, 1, 1};
  std::array<double, 3> R{1, 1, 1};
  std::array<double, 3> F{1, 1, 1};
  std::array<double, 3> G{1, 1, 1};
  std::array<double, 3> terminal{100, 100, 100};
  std::array<double, 3> rate{0, 0, 0};  // W_D on u(j) - u(j-1), u(-1) measured (0: the paper's cost)
  std::array<double, 3> input_min{-2, -2, -2};
  std::array<double, 3> input_max{2, 2, 2};
  UpperKinematics kinematics = UpperKinematics::kNonlinear;
  SolverBackend solver = SolverBackend::kCeres;  // "ceres" | "reference"
};

struct LowerConfig {
  std::array<double, 3> Q{1, 1, 1};
  std::array<double, 2> R{1, 1};
  std::array<double, 2> input_min{-1, -1};
  std::array<double, 2> input_max{1, 1};
  int substeps = 1;
  LowerReference reference = LowerReference::kFirst;
  // tau_eq of the cost |tau - tau_eq|^2_Rd: the steady-state input that holds
  // nu_ref, that input clipped to the bounds, or zero. Default (unset): the
  // vessel preset's (VesselModel::input_reference).
  std::optional<InputReference> input_reference;
  std::optional<int> np;  // default: the upper layer's
  std::optional<int> nc;
  SolverBackend solver = SolverBackend::kCeres;  // "ceres" | "reference"
};

struct ReferenceConfig {
  std::array<double, 2> start{2, 8};
  double heading = 0.0;  // rad, world frame
  double speed = 1.0;    // L/s
  // Straight segments and arcs from start along heading, then straight on
  // (path.h); empty: the paper's straight line.
  std::vector<PathPiece> path;
};

struct TopologyConfig {
  // Directed sender -> receiver edges, 1-based ids.
  std::vector<std::array<int, 2>> edges{{1, 2}, {1, 3}, {2, 4}, {2, 5}, {3, 5}, {3, 6}};
  // receiver id -> ordered backup senders.
  std::map<int, std::vector<int>> backups{{4, {5}}, {6, {5}}};
};

// One-sided CUSUM on the residual (SPEC §8.3): g(t) = max(0, g(t-1) + r(t) -
// drift), declared when g >= threshold.
struct CusumConfig {
  double drift = 0.1;      // nu (L)
  double threshold = 0.5;  // h (L)
};
// Chi-square-type window: sum of r^2 over the link's last `length`
// residuals, declared when >= threshold.
struct WindowConfig {
  int length = 5;          // W (residuals)
  double threshold = 0.5;  // c (L^2)
  // The longest window: the test sums the window afresh at each residual.
  static constexpr int kMaxLength = 1'000;
};

struct PvConfig {
  double sigma = 0.5;  // detection threshold on r_ij (L)
  double gain = 1.0;   // compensation gain kappa
  ResidualComponents residual = ResidualComponents::kXY;
  DetectorKind detector = DetectorKind::kThreshold;
  int drop_timeout = 1;  // missing messages before a drop is declared
  CusumConfig cusum;
  WindowConfig window;
};

// A row of USVDMPC_DETECTORS.
struct DetectorDescriptor {
  DetectorKind kind;
  const char* name;
  const char* threshold_key;
  double (*threshold)(const PvConfig& pv);  // the value at threshold_key
  const char* statistic;
};
inline constexpr DetectorDescriptor kDetectorDescriptors[] = {
#define USVDMPC_DETECTOR_ROW(id, name, field, statistic)                               \
  {DetectorKind::id, name, "pv." #field, [](const PvConfig& pv) { return pv.field; }, \
   statistic},
    USVDMPC_DETECTORS(USVDMPC_DETECTOR_ROW)
#undef USVDMPC_DETECTOR_ROW
};
inline constexpr size_t kDetectorCount = std::size(kDetectorDescriptors);
// Every kind, in the list's order (for readers that name the choices).
inline constexpr std::array<DetectorKind, kDetectorCount> kDetectorKinds = [] {
  std::array<DetectorKind, kDetectorCount> kinds{};
  for (size_t i = 0; i < kDetectorCount; ++i) kinds[i] = kDetectorDescriptors[i].kind;
  return kinds;
}();
const DetectorDescriptor& DescriptorOf(DetectorKind kind);

// The detectors' parameters, one row each: the detector, the parameter's
// field in PvConfig (its scenario path is "pv." and the field) and the
// values a scenario may give it. The scenario reader and writer read this
// list for the detectors' part of `pv` (src/io/reader_network.cc,
// src/io/scenario_writer.cc; tests/detector_test.cc checks that they agree),
// so a new detector is a row here and its class and factory row in
// src/agent/detector.cc.
#define USVDMPC_DETECTOR_PARAMETERS(X)  \
  X(kThreshold, sigma, kPositive)       \
  X(kCusum, cusum.drift, kNonNegative)  \
  X(kCusum, cusum.threshold, kPositive) \
  X(kWindow, window.length, kWindowLength) \
  X(kWindow, window.threshold, kPositive)
struct DetectorParameter {
  enum class Range {
    kPositive,     // a number > 0
    kNonNegative,  // a number >= 0
    kWindowLength  // an integer in [1, WindowConfig::kMaxLength]
  };
  DetectorKind kind;
  const char* field;  // under pv: "sigma", "cusum.drift"
  Range range;
  double (*get)(const PvConfig& pv);
  void (*set)(PvConfig* pv, double value);  // an integer field takes the value as is
};
inline constexpr DetectorParameter kDetectorParameters[] = {
#define USVDMPC_DETECTOR_PARAMETER_ROW(id, path, range)                                       \
  {DetectorKind::id, #path, DetectorParameter::Range::range,                                   \
   [](const PvConfig& pv) { return static_cast<double>(pv.path); },                            \
   [](PvConfig* pv, double value) { pv->path = static_cast<decltype(pv->path)>(value); }},
    USVDMPC_DETECTOR_PARAMETERS(USVDMPC_DETECTOR_PARAMETER_ROW)
#undef USVDMPC_DETECTOR_PARAMETER_ROW
};
// The kind `pv.detector` names; nullopt for an unknown name.
std::optional<DetectorKind> DetectorKindFromName(std::string_view name);

struct CurrentConfig {
  double speed = 0.0;      // L/s, world frame
  double direction = 0.0;  // rad, direction the water flows toward
};
struct ForceConfig {
  double surge = 0.0, sway = 0.0, yaw = 0.0;  // body-frame tau_d
};
struct GustConfig {
  double std = 0.0;  // stationary std per axis, L/s
  double tau = 10.0;  // correlation time, s
};
struct DisturbanceConfig {
  CurrentConfig current;
  ForceConfig force;
  GustConfig gust;
};

// What each vessel measures of its own state (SPEC §6.2 step 2): the truth
// plus a constant bias plus independent zero-mean Gaussian noise, per
// component, drawn afresh at every measurement. The metrics use the truth.
struct SensingConfig {
  std::array<double, 3> pose_std{0, 0, 0};   // x, y (L), psi (rad): world frame
  std::array<double, 3> pose_bias{0, 0, 0};
  std::array<double, 3> velocity_std{0, 0, 0};  // u, v (L/s), r (rad/s): body frame
  std::array<double, 3> velocity_bias{0, 0, 0};
  bool exact_pose() const;
  bool exact_velocity() const;
};

// Network conditions apart from faults (SPEC §6.2 step 6; experiments/README.md
// "Network conditions"). After the faults have acted on a message (as sent),
// the channel may lose it, independently (Bernoulli, `loss`) or in bursts
// (Gilbert-Elliott, `burst`), and delays the rest by a whole number of steps
// (`latency`). A lost message never reaches its receiver, so it is never
// verified; the receiver counts a step at which nothing (new) arrives as a
// missing message, as it does a dropped one.

// Delay of each message in whole steps, uniform on the integers [min, max]
// (min = max: fixed); 0 is delivery in the step it was sent, the paper's.
struct LatencyConfig {
  int min = 0;
  int max = 0;
  bool zero() const { return max == 0; }
  bool operator==(const LatencyConfig& o) const { return min == o.min && max == o.max; }
};

// Gilbert-Elliott channel of one link: a two-state Markov chain over the
// steps, good -> bad with probability p, bad -> good with probability r, and
// each message lost with loss_good / loss_bad in the state of its step. The
// chain starts from its stationary law, P(bad) = p / (p + r) (good when
// p + r = 0). Stationary loss rate (p loss_bad + r loss_good) / (p + r);
// mean bad run 1 / r steps.
struct BurstConfig {
  double p = 0.0;
  double r = 1.0;
  double loss_good = 0.0;
  double loss_bad = 1.0;
  // Never loses a message: the chain never leaves the good state, which
  // loses nothing.
  bool off() const { return p <= 0.0 && loss_good <= 0.0; }
  bool operator==(const BurstConfig& o) const {
    return p == o.p && r == o.r && loss_good == o.loss_good && loss_bad == o.loss_bad;
  }
};

// What one link has instead of the fleet-wide values: each key it lists
// replaces the fleet-wide one for that link, each key it omits inherits it.
struct LinkNetworkConfig {
  std::array<int, 2> link{0, 0};         // [sender, receiver], 1-based
  std::optional<double> loss;            // probability in [0, 1]
  std::optional<LatencyConfig> latency;  // the whole object
  std::optional<BurstConfig> burst;      // the whole object
};
struct NetworkConfig {
  double loss = 0.0;  // every link's, unless listed in `links`
  LatencyConfig latency;
  BurstConfig burst;
  OutOfOrder out_of_order = OutOfOrder::kDiscard;  // every link's
  std::vector<LinkNetworkConfig> links;  // per-link values, each link once
  // The values for sender -> receiver (1-based).
  double LossOn(int sender, int receiver) const;
  LatencyConfig LatencyOn(int sender, int receiver) const;
  BurstConfig BurstOn(int sender, int receiver) const;
  // Some link may lose or delay a message: the network is counted in the
  // outputs (`metrics.network`). False for the defaults, loss 0, latency 0
  // and a burst chain with p = 0 and loss_good = 0.
  bool Active() const;
};

struct FaultConfig {
  FaultType type = FaultType::kBias;
  std::array<int, 2> link{0, 0};  // [sender, receiver] for link faults
  int agent = 0;                   // vessel id for vessel faults
  int start = 0;                   // first corrupted step
  int end = 0;                     // first step no longer corrupted
  double magnitude = 0.0;
  double direction = 0.0;  // rad, for bias/ramp shifts
};

// The model both layers of every controller predict with (SPEC §15
// `controller`): the plant's preset unless `vessel` names another, with
// relative errors of mass, inertia and damping (0: exact).
struct ControllerConfig {
  std::optional<std::string> vessel;
  double mass_error = 0.0;     // mass and added mass scaled by 1 + this
  double inertia_error = 0.0;  // I_z and N_rdot
  double damping_error = 0.0;  // every damping coefficient
};

// One class of a mixed fleet (scenario `vessels`, experiments/README.md
// "Mixed fleets"): the vessels it lists get their own hull preset, a hull
// perturbed from that preset, their own controller model and their own
// layer bounds; every other vessel keeps the fleet-wide values. Resolved on
// load: every field below holds the value in force for the class.
struct HullPerturbation {
  double mass_error = 0.0;     // the hull's mass and added mass times 1 + this
  double inertia_error = 0.0;  // I_z and N_rdot
  double damping_error = 0.0;  // every damping coefficient
  bool none() const { return mass_error == 0.0 && inertia_error == 0.0 && damping_error == 0.0; }
};
struct VesselClassConfig {
  std::vector<int> ids;  // 1-based, ascending; each vessel in one class at most
  std::string vessel;    // the hulls' preset
  HullPerturbation hull;
  ControllerConfig controller;
  std::array<double, 3> upper_input_min{}, upper_input_max{};
  std::array<double, 2> lower_input_min{}, lower_input_max{};
};

struct SuccessConfig {
  double tolerance = 0.1;
  int hold = 3;
  int settle_within = 20;
  int recover_within = 10;
  double diverged = 100.0;
  // A step is below the safety distance when two vessels are closer than
  // this (L); 0: never. With fail_on_collision a trial with such a step is
  // not a success.
  double safety_distance = 0.0;
  bool fail_on_collision = false;
};

struct Scenario {
  std::string name = "paper";
  int steps = 50;
  double dt = 2.0;  // control period T (s)
  PlantMode plant = PlantMode::kKinematic;
  std::string vessel = "paper";
  // Of every length in the scenario and its outputs; the vessel preset's
  // unless the file sets it ("L" for the paper, "m" for CyberShip II).
  std::string length_unit = "L";
  std::optional<double> integrator_dt;  // default dt / 20
  Algorithm algorithm = Algorithm::kDmpcPv;
  HorizonConfig horizon;
  UpperConfig upper;
  LowerConfig lower;
  ReferenceConfig reference;
  std::vector<std::array<double, 2>> offsets{{0, 0}, {-1, 1}, {-1, -1},
                                             {-2, 2}, {-2, 0}, {-2, -2}};
  std::vector<std::array<double, 3>> initial_poses{{2, 8, 1}, {2, 9, 1}, {2, 7, 1},
                                                   {2, 10, 1}, {2, 8, 1}, {2, 6, 1}};
  // Empty means "uniform": every vessel at (reference speed, 0, 0).
  std::vector<std::array<double, 3>> initial_velocities;
  TopologyConfig topology;
  PvConfig pv;
  DisturbanceConfig disturbance;
  SensingConfig sensing;
  NetworkConfig network;
  std::vector<FaultConfig> faults;
  ControllerConfig controller;
  // Mixed fleets: classes of vessels apart from the fleet-wide values above
  // (empty: every vessel is `vessel`, with `controller` and the layers' bounds).
  std::vector<VesselClassConfig> vessel_classes;
  SuccessConfig success;

  int num_vessels() const { return static_cast<int>(offsets.size()); }
  double integrator_step() const { return integrator_dt ? *integrator_dt : dt / 20.0; }
  int lower_np() const { return lower.np ? *lower.np : horizon.np; }
  int lower_nc() const { return lower.nc ? *lower.nc : horizon.nc; }
  // The class of vessel i (0-based) in vessel_classes, or -1: the fleet-wide
  // values.
  int ClassOf(int i) const;
  // Some vessel is in no class (it has the fleet-wide values).
  bool HasFleetWideVessels() const;
  // The scenario as class k (0 <= k < vessel_classes.size()) sees it: its
  // preset, controller and bounds in the fleet-wide fields, no classes.
  Scenario ForClass(int k) const;
};

}  // namespace usvdmpc
