// The sections of a scenario that set what a trial meets and what counts as
// success: the reference and its path, disturbance, sensing, faults, success.
#include "io/reader_common.h"

#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace usvdmpc::internal {

void ScenarioParser::ParseReference(const json& v, ReferenceConfig* r) const {
  CheckKeys(v, "reference", {"start", "heading", "speed", "path"});
  if (const json* x = Find(v, "start")) r->start = Vector<2>(*x, "reference.start");
  if (const json* x = Find(v, "heading")) r->heading = Number(*x, "reference.heading");
  if (const json* x = Find(v, "speed")) r->speed = NonNegative(*x, "reference.speed");
  if (const json* x = Find(v, "path")) ParsePath(*x, &r->path);
}

// reference.path: [{"type": "straight", "length": L} |
//                  {"type": "arc", "radius": R, "angle": a}, ...]
void ScenarioParser::ParsePath(const json& v, std::vector<PathPiece>* pieces) const {
  List(v, "reference.path");
  if (v.size() > static_cast<std::size_t>(kMaxPathPieces)) {
    Fail("reference.path", "at most " + std::to_string(kMaxPathPieces) +
                               " pieces (the cap on path pieces), got " + std::to_string(v.size()));
  }
  pieces->clear();
  for (std::size_t k = 0; k < v.size(); ++k) {
    const std::string path = Element("reference.path", k);
    const json& item = v[k];
    if (!item.is_object()) Fail(path, "expected an object {\"type\": \"straight\" | \"arc\", ...}");
    const json* type = Find(item, "type");
    if (!type) Fail(Child(path, "type"), "required: \"straight\" or \"arc\"");
    const std::string name = String(*type, Child(path, "type"));
    PathPiece piece;
    if (name == "straight") {
      CheckKeys(item, path, {"type", "length"});
      const json* length = Find(item, "length");
      if (!length) Fail(Child(path, "length"), "required for a straight piece");
      piece.type = PathPieceType::kStraight;
      piece.length = Positive(*length, Child(path, "length"));
    } else if (name == "arc") {
      CheckKeys(item, path, {"type", "radius", "angle"});
      const json* radius = Find(item, "radius");
      const json* angle = Find(item, "angle");
      if (!radius) Fail(Child(path, "radius"), "required for an arc");
      if (!angle) Fail(Child(path, "angle"), "required for an arc (rad, + to the left)");
      piece.type = PathPieceType::kArc;
      piece.radius = Positive(*radius, Child(path, "radius"));
      piece.angle = Number(*angle, Child(path, "angle"));
      if (piece.angle == 0.0 || std::abs(piece.angle) > 8.0 * std::acos(-1.0)) {
        Fail(Child(path, "angle"), "an arc turns by a non-zero angle of at most 8 pi rad, got " +
                                       FormatNumber(piece.angle));
      }
    } else {
      Fail(Child(path, "type"), "unknown path piece \"" + name + "\": \"straight\" or \"arc\"");
    }
    pieces->push_back(piece);
  }
}

void ScenarioParser::ParseDisturbance(const json& v, DisturbanceConfig* d) const {
  CheckKeys(v, "disturbance", {"current", "force", "gust"});
  if (const json* c = Find(v, "current")) {
    CheckKeys(*c, "disturbance.current", {"speed", "direction"});
    if (const json* x = Find(*c, "speed")) {
      d->current.speed = NonNegative(*x, "disturbance.current.speed");
    }
    if (const json* x = Find(*c, "direction")) {
      d->current.direction = Number(*x, "disturbance.current.direction");
    }
  }
  if (const json* f = Find(v, "force")) {
    CheckKeys(*f, "disturbance.force", {"surge", "sway", "yaw"});
    if (const json* x = Find(*f, "surge")) d->force.surge = Number(*x, "disturbance.force.surge");
    if (const json* x = Find(*f, "sway")) d->force.sway = Number(*x, "disturbance.force.sway");
    if (const json* x = Find(*f, "yaw")) d->force.yaw = Number(*x, "disturbance.force.yaw");
  }
  if (const json* g = Find(v, "gust")) {
    CheckKeys(*g, "disturbance.gust", {"std", "tau"});
    if (const json* x = Find(*g, "std")) d->gust.std = NonNegative(*x, "disturbance.gust.std");
    if (const json* x = Find(*g, "tau")) d->gust.tau = Positive(*x, "disturbance.gust.tau");
  }
}

void ScenarioParser::ParseSensing(const json& v, SensingConfig* c) const {
  CheckKeys(v, "sensing", {"pose_std", "pose_bias", "velocity_std", "velocity_bias"});
  if (const json* x = Find(v, "pose_std")) c->pose_std = Weights<3>(*x, "sensing.pose_std");
  if (const json* x = Find(v, "pose_bias")) c->pose_bias = Vector<3>(*x, "sensing.pose_bias");
  if (const json* x = Find(v, "velocity_std")) {
    c->velocity_std = Weights<3>(*x, "sensing.velocity_std");
  }
  if (const json* x = Find(v, "velocity_bias")) {
    c->velocity_bias = Vector<3>(*x, "sensing.velocity_bias");
  }
}

void ScenarioParser::ParseFaults(const json& v, Scenario* s) const {
  List(v, "faults");
  if (v.size() > static_cast<std::size_t>(kMaxFaults)) {
    Fail("faults", "at most " + std::to_string(kMaxFaults) + " faults (the cap on faults), got " +
                       std::to_string(v.size()));
  }
  const int n = s->num_vessels();
  const Topology topology = BuildTopology(s->topology, n);
  s->faults.clear();
  for (std::size_t k = 0; k < v.size(); ++k) {
    const std::string path = Element("faults", k);
    const json& f = v[k];
    CheckKeys(f, path, {"type", "link", "agent", "start", "end", "magnitude", "direction"});
    FaultConfig fault;
    const json* type = Find(f, "type");
    if (!type) Fail(Child(path, "type"), "required");
    fault.type = Enum(*type, Child(path, "type"), kFaultTypes);
    const std::string type_name = ToString(fault.type);
    const json* link = Find(f, "link");
    const json* agent = Find(f, "agent");
    if (IsLinkFault(fault.type)) {
      if (agent)
        Fail(Child(path, "agent"), "a " + type_name + " fault targets a link, not an agent");
      if (!link) Fail(Child(path, "link"), "required for a " + type_name + " fault");
      fault.link = Link(*link, Child(path, "link"), topology);
    } else {
      if (link)
        Fail(Child(path, "link"), "a " + type_name + " fault targets an agent, not a link");
      if (!agent) Fail(Child(path, "agent"), "required for a " + type_name + " fault");
      fault.agent = VesselId(*agent, Child(path, "agent"), 1, n);
    }
    const json* start = Find(f, "start");
    if (!start) Fail(Child(path, "start"), "required");
    fault.start = Integer(*start, Child(path, "start"), 0, std::numeric_limits<int>::max() - 1);
    const json* end = Find(f, "end");
    if (!end) Fail(Child(path, "end"), "required");
    fault.end = Integer(*end, Child(path, "end"), std::numeric_limits<int>::min(),
                        std::numeric_limits<int>::max());
    if (fault.end <= fault.start) {
      Fail(Child(path, "end"), "must be after start (" + std::to_string(fault.start) +
                                   "): the window is [start, end), got " +
                                   std::to_string(fault.end));
    }
    const json* magnitude = Find(f, "magnitude");
    if (!magnitude) Fail(Child(path, "magnitude"), "required");
    fault.magnitude = NonNegative(*magnitude, Child(path, "magnitude"));
    if (fault.type == FaultType::kActuator && fault.magnitude > 1.0) {
      Fail(Child(path, "magnitude"),
           "an actuator fault scales inputs by 1 - magnitude, so it must be <= 1, got " +
               FormatNumber(fault.magnitude));
    }
    if (const json* x = Find(f, "direction"))
      fault.direction = Number(*x, Child(path, "direction"));
    s->faults.push_back(fault);
  }
}

void ScenarioParser::ParseSuccess(const json& v, SuccessConfig* c) const {
  CheckKeys(v, "success",
            {"tolerance", "hold", "settle_within", "recover_within", "diverged",
             "safety_distance", "fail_on_collision"});
  const int int_max = std::numeric_limits<int>::max();
  if (const json* x = Find(v, "tolerance")) c->tolerance = Positive(*x, "success.tolerance");
  if (const json* x = Find(v, "hold")) c->hold = Integer(*x, "success.hold", 1, int_max);
  if (const json* x = Find(v, "settle_within")) {
    c->settle_within = Integer(*x, "success.settle_within", 0, int_max);
  }
  if (const json* x = Find(v, "recover_within")) {
    c->recover_within = Integer(*x, "success.recover_within", 0, int_max);
  }
  if (const json* x = Find(v, "diverged")) c->diverged = Number(*x, "success.diverged");
  if (!(c->diverged > c->tolerance)) {
    Fail("success.diverged", "must exceed success.tolerance = " + FormatNumber(c->tolerance) +
                                 ", got " + FormatNumber(c->diverged));
  }
  if (const json* x = Find(v, "safety_distance")) {
    c->safety_distance = NonNegative(*x, "success.safety_distance");
  }
  if (const json* x = Find(v, "fail_on_collision")) {
    c->fail_on_collision = Boolean(*x, "success.fail_on_collision");
  }
}

}  // namespace usvdmpc::internal
