// The writer: a Scenario as its resolved document (every key present), which
// reads back to the same Scenario.
#include <algorithm>
#include <array>
#include <string>
#include <vector>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {

using nlohmann::json;

namespace {

// lower.input_reference as a resolved document states it: the file's
// reading, else the one of the controller model's preset (SPEC §10). When
// the classes of a mixed fleet have controller presets of different default
// readings it stays null (unset), so that each class takes its own again
// when the document is read back.
json ResolvedInputReference(const Scenario& s) {
  if (s.lower.input_reference) return ToString(*s.lower.input_reference);
  const auto reading = [](const ControllerConfig& c, const std::string& vessel) {
    return MakeVesselModel(c.vessel.value_or(vessel)).input_reference;
  };
  const InputReference fleet = reading(s.controller, s.vessel);
  for (const VesselClassConfig& c : s.vessel_classes) {
    if (reading(c.controller, c.vessel) != fleet) return nullptr;
  }
  return ToString(fleet);
}

}  // namespace

json ScenarioToJson(const Scenario& s) {
  const auto list2 = [](const std::vector<std::array<double, 2>>& v) {
    json out = json::array();
    for (const auto& e : v) out.push_back(e);
    return out;
  };
  const auto list3 = [](const std::vector<std::array<double, 3>>& v) {
    json out = json::array();
    for (const auto& e : v) out.push_back(e);
    return out;
  };

  json doc;
  doc["name"] = s.name;
  doc["steps"] = s.steps;
  doc["dt"] = s.dt;
  doc["plant"] = ToString(s.plant);
  doc["vessel"] = s.vessel;
  doc["length_unit"] = s.length_unit;
  doc["integrator_dt"] = s.integrator_step();
  doc["algorithm"] = ToString(s.algorithm);
  doc["horizon"] = {{"np", s.horizon.np}, {"nc", s.horizon.nc}};
  doc["upper"] = {{"Q", s.upper.Q},
                  {"R", s.upper.R},
                  {"F", s.upper.F},
                  {"G", s.upper.G},
                  {"terminal", s.upper.terminal},
                  {"rate", s.upper.rate},
                  {"input_min", s.upper.input_min},
                  {"input_max", s.upper.input_max},
                  {"kinematics", ToString(s.upper.kinematics)},
                  {"solver", ToString(s.upper.solver)}};
  doc["lower"] = {{"Q", s.lower.Q},
                  {"R", s.lower.R},
                  {"input_min", s.lower.input_min},
                  {"input_max", s.lower.input_max},
                  {"substeps", s.lower.substeps},
                  {"reference", ToString(s.lower.reference)},
                  // Resolved: the preset's reading unless the scenario sets one.
                  {"input_reference", ResolvedInputReference(s)},
                  {"np", s.lower_np()},
                  {"nc", s.lower_nc()},
                  {"solver", ToString(s.lower.solver)}};
  json path = json::array();
  for (const PathPiece& piece : s.reference.path) {
    if (piece.type == PathPieceType::kStraight) {
      path.push_back({{"type", "straight"}, {"length", piece.length}});
    } else {
      path.push_back({{"type", "arc"}, {"radius", piece.radius}, {"angle", piece.angle}});
    }
  }
  doc["reference"] = {{"start", s.reference.start},
                      {"heading", s.reference.heading},
                      {"speed", s.reference.speed},
                      {"path", path}};
  doc["formation"] = {{"offsets", list2(s.offsets)}};
  doc["initial"] = {{"poses", list3(s.initial_poses)}};
  if (s.initial_velocities.empty()) {
    doc["initial"]["velocities"] = "uniform";
  } else {
    doc["initial"]["velocities"] = list3(s.initial_velocities);
  }
  json edges = json::array();
  for (const auto& e : s.topology.edges) edges.push_back(e);
  json backups = json::object();
  for (const auto& [receiver, senders] : s.topology.backups) {
    backups[std::to_string(receiver)] = senders;
  }
  doc["topology"] = {{"edges", edges}, {"backups", backups}};
  doc["pv"] = {{"gain", s.pv.gain},
               {"residual", ToString(s.pv.residual)},
               {"detector", ToString(s.pv.detector)},
               {"drop_timeout", s.pv.drop_timeout}};
  // The detectors' parameters from USVDMPC_DETECTOR_PARAMETERS, each at
  // pv.<field> ("cusum.drift" under pv.cusum); a whole count is written as an
  // integer, as the reader wants it.
  for (const DetectorParameter& p : kDetectorParameters) {
    std::string pointer = std::string("/pv/") + p.field;
    std::replace(pointer.begin(), pointer.end(), '.', '/');
    const double value = p.get(s.pv);
    doc[json::json_pointer(pointer)] = p.range == DetectorParameter::Range::kWindowLength
                                           ? json(static_cast<int>(value))
                                           : json(value);
  }
  const DisturbanceConfig& d = s.disturbance;
  doc["disturbance"] = {
      {"current", {{"speed", d.current.speed}, {"direction", d.current.direction}}},
      {"force", {{"surge", d.force.surge}, {"sway", d.force.sway}, {"yaw", d.force.yaw}}},
      {"gust", {{"std", d.gust.std}, {"tau", d.gust.tau}}}};
  doc["sensing"] = {{"pose_std", s.sensing.pose_std},
                    {"pose_bias", s.sensing.pose_bias},
                    {"velocity_std", s.sensing.velocity_std},
                    {"velocity_bias", s.sensing.velocity_bias}};
  // Latency and bursts are written only where they are set to something
  // other than their defaults, so that a document without them reads as it
  // did before they existed.
  const auto latency_json = [](const LatencyConfig& l) {
    return json{{"min", l.min}, {"max", l.max}};
  };
  const auto burst_json = [](const BurstConfig& b) {
    return json{{"p", b.p}, {"r", b.r}, {"loss_good", b.loss_good}, {"loss_bad", b.loss_bad}};
  };
  json network_links = json::array();
  for (const LinkNetworkConfig& l : s.network.links) {
    json entry = {{"link", l.link}};
    if (l.loss) entry["loss"] = *l.loss;
    if (l.latency) entry["latency"] = latency_json(*l.latency);
    if (l.burst) entry["burst"] = burst_json(*l.burst);
    network_links.push_back(entry);
  }
  doc["network"] = {{"loss", s.network.loss}, {"links", network_links}};
  if (!(s.network.latency == LatencyConfig{})) {
    doc["network"]["latency"] = latency_json(s.network.latency);
  }
  if (!(s.network.burst == BurstConfig{})) doc["network"]["burst"] = burst_json(s.network.burst);
  if (s.network.out_of_order != OutOfOrder::kDiscard) {
    doc["network"]["out_of_order"] = ToString(s.network.out_of_order);
  }
  json faults = json::array();
  for (const FaultConfig& f : s.faults) {
    json fault = {{"type", ToString(f.type)},
                  {"start", f.start},
                  {"end", f.end},
                  {"magnitude", f.magnitude},
                  {"direction", f.direction}};
    if (IsLinkFault(f.type)) {
      fault["link"] = f.link;
    } else {
      fault["agent"] = f.agent;
    }
    faults.push_back(fault);
  }
  doc["faults"] = faults;
  doc["controller"] = {{"vessel", s.controller.vessel ? json(*s.controller.vessel) : json(nullptr)},
                       {"mass", s.controller.mass_error},
                       {"inertia", s.controller.inertia_error},
                       {"damping", s.controller.damping_error}};
  if (!s.vessel_classes.empty()) {
    json classes = json::array();
    for (const VesselClassConfig& c : s.vessel_classes) {
      classes.push_back(
          {{"ids", c.ids},
           {"vessel", c.vessel},
           {"hull",
            {{"mass", c.hull.mass_error},
             {"inertia", c.hull.inertia_error},
             {"damping", c.hull.damping_error}}},
           {"controller",
            {{"vessel", c.controller.vessel ? json(*c.controller.vessel) : json(nullptr)},
             {"mass", c.controller.mass_error},
             {"inertia", c.controller.inertia_error},
             {"damping", c.controller.damping_error}}},
           {"upper", {{"input_min", c.upper_input_min}, {"input_max", c.upper_input_max}}},
           {"lower", {{"input_min", c.lower_input_min}, {"input_max", c.lower_input_max}}}});
    }
    doc["vessels"] = classes;
  }
  doc["success"] = {{"tolerance", s.success.tolerance},
                    {"hold", s.success.hold},
                    {"settle_within", s.success.settle_within},
                    {"recover_within", s.success.recover_within},
                    {"diverged", s.success.diverged},
                    {"safety_distance", s.success.safety_distance},
                    {"fail_on_collision", s.success.fail_on_collision}};
  return doc;
}

}  // namespace usvdmpc
