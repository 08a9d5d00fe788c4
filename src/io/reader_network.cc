// The detectors' and the network's sections of a scenario: pv, and network
// with its latency, bursts and per-link conditions.
#include "io/reader_common.h"

#include <algorithm>
#include <array>
#include <cstddef>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace usvdmpc::internal {

namespace {

// A detector parameter's field is "name" (a key of pv) or "group.name" (a key
// of the object pv.group); the reader knows no deeper field.
constexpr bool HasAtMostOneDot(std::string_view field) {
  const std::size_t dot = field.find('.');
  return dot == std::string_view::npos || field.find('.', dot + 1) == std::string_view::npos;
}
constexpr bool FieldsAreReadable() {
  for (const DetectorParameter& p : kDetectorParameters) {
    if (!HasAtMostOneDot(p.field)) return false;
  }
  return true;
}
static_assert(FieldsAreReadable(),
              "a field of USVDMPC_DETECTOR_PARAMETERS is \"name\" or \"group.name\"");

// The part of a field before its dot: the key of pv it lives under.
std::string_view Group(std::string_view field) { return field.substr(0, field.find('.')); }
bool IsGrouped(std::string_view field) { return field.find('.') != std::string_view::npos; }
// The part after it: the key within pv.group ("drift" of "cusum.drift").
std::string Member(std::string_view field) {
  return std::string(field.substr(field.find('.') + 1));
}

// The groups (pv.cusum, pv.window), each once, in the list's order.
std::vector<std::string> Groups() {
  std::vector<std::string> groups;
  for (const DetectorParameter& p : kDetectorParameters) {
    const std::string group(Group(p.field));
    if (IsGrouped(p.field) && std::find(groups.begin(), groups.end(), group) == groups.end()) {
      groups.push_back(group);
    }
  }
  return groups;
}

}  // namespace

// The detectors' part of pv is read from USVDMPC_DETECTOR_PARAMETERS, so that
// a new detector's parameters are read (and written, scenario_writer.cc)
// without a change here.
void ScenarioParser::ReadDetectorParameter(const json& v, const DetectorParameter& p,
                                           PvConfig* pv) const {
  const std::string path = std::string("pv.") + p.field;
  switch (p.range) {
    case DetectorParameter::Range::kPositive:
      p.set(pv, Positive(v, path));
      return;
    case DetectorParameter::Range::kNonNegative:
      p.set(pv, NonNegative(v, path));
      return;
    case DetectorParameter::Range::kWindowLength:
      p.set(pv, Integer(v, path, 1, WindowConfig::kMaxLength));
      return;
  }
}

void ScenarioParser::ParsePv(const json& v, PvConfig* pv) const {
  std::vector<std::string> keys{"gain", "residual", "detector", "drop_timeout"};
  for (const DetectorParameter& p : kDetectorParameters) {
    const std::string key(Group(p.field));
    if (std::find(keys.begin(), keys.end(), key) == keys.end()) keys.push_back(key);
  }
  CheckKeys(v, "pv", keys);
  // The values are checked in the order they always were (the ungrouped
  // parameters such as sigma, pv's own keys, then each group), so that a
  // document with several bad values is refused at the same one.
  for (const DetectorParameter& p : kDetectorParameters) {
    if (IsGrouped(p.field)) continue;
    if (const json* x = Find(v, p.field)) ReadDetectorParameter(*x, p, pv);
  }
  if (const json* x = Find(v, "gain")) pv->gain = NonNegative(*x, "pv.gain");
  if (const json* x = Find(v, "residual")) pv->residual = Enum(*x, "pv.residual", kResiduals);
  if (const json* x = Find(v, "detector")) pv->detector = Enum(*x, "pv.detector", kDetectorKinds);
  if (const json* x = Find(v, "drop_timeout")) {
    pv->drop_timeout = Integer(*x, "pv.drop_timeout", 1, std::numeric_limits<int>::max());
  }
  for (const std::string& group : Groups()) {
    const json* g = Find(v, group.c_str());
    if (!g) continue;
    std::vector<std::string> members;
    for (const DetectorParameter& p : kDetectorParameters) {
      if (IsGrouped(p.field) && Group(p.field) == group) members.push_back(Member(p.field));
    }
    CheckKeys(*g, "pv." + group, members);
    for (const DetectorParameter& p : kDetectorParameters) {
      if (!IsGrouped(p.field) || Group(p.field) != group) continue;
      if (const json* x = Find(*g, Member(p.field).c_str())) ReadDetectorParameter(*x, p, pv);
    }
  }
}

double ScenarioParser::Probability(const json& v, const std::string& path) const {
  const double x = Number(v, path);
  if (!(x >= 0.0 && x <= 1.0)) Fail(path, "a probability in [0, 1], got " + FormatNumber(x));
  return x;
}

// `{"fixed": d}` or `{"min": a, "max": b}` (each defaulting to 0), whole
// steps in [0, kMaxLatency]; a null `fixed` is unset (the defaults
// document's).
LatencyConfig ScenarioParser::ParseLatency(const json& v, const std::string& path) const {
  CheckKeys(v, path, {"fixed", "min", "max"});
  LatencyConfig c;
  if (const json* x = FindSet(v, "fixed")) {
    for (const char* other : {"min", "max"}) {
      if (Find(v, other)) {
        Fail(Child(path, other), std::string("exclusive with ") + Child(path, "fixed") +
                                     " (fixed d is min = max = d)");
      }
    }
    c.min = c.max = Integer(*x, Child(path, "fixed"), 0, kMaxLatency);
    return c;
  }
  if (const json* x = Find(v, "min")) c.min = Integer(*x, Child(path, "min"), 0, kMaxLatency);
  if (const json* x = Find(v, "max")) c.max = Integer(*x, Child(path, "max"), 0, kMaxLatency);
  if (c.max < c.min) {
    Fail(Child(path, "max"), "must be at least " + Child(path, "min") + " = " +
                                 std::to_string(c.min) + ", got " + std::to_string(c.max));
  }
  return c;
}

BurstConfig ScenarioParser::ParseBurst(const json& v, const std::string& path) const {
  CheckKeys(v, path, {"p", "r", "loss_good", "loss_bad"});
  BurstConfig c;
  if (const json* x = Find(v, "p")) c.p = Probability(*x, Child(path, "p"));
  if (const json* x = Find(v, "r")) c.r = Probability(*x, Child(path, "r"));
  if (const json* x = Find(v, "loss_good")) c.loss_good = Probability(*x, Child(path, "loss_good"));
  if (const json* x = Find(v, "loss_bad")) c.loss_bad = Probability(*x, Child(path, "loss_bad"));
  return c;
}

void ScenarioParser::ParseNetwork(const json& v, Scenario* s) const {
  CheckKeys(v, "network", {"loss", "latency", "burst", "out_of_order", "links"});
  NetworkConfig& c = s->network;
  if (const json* x = Find(v, "loss")) c.loss = Probability(*x, "network.loss");
  if (const json* x = Find(v, "out_of_order")) {
    c.out_of_order = Enum(*x, "network.out_of_order", kOutOfOrder);
  }
  if (const json* x = Find(v, "latency")) c.latency = ParseLatency(*x, "network.latency");
  if (const json* x = Find(v, "burst")) c.burst = ParseBurst(*x, "network.burst");
  if (const json* x = Find(v, "links")) {
    List(*x, "network.links");
    const Topology topology = BuildTopology(s->topology, s->num_vessels());
    c.links.clear();
    for (std::size_t k = 0; k < x->size(); ++k) {
      const std::string path = Element("network.links", k);
      const json& e = (*x)[k];
      CheckKeys(e, path, {"link", "loss", "latency", "burst"});
      LinkNetworkConfig l;
      const json* link = Find(e, "link");
      if (!link) Fail(Child(path, "link"), "required");
      l.link = Link(*link, Child(path, "link"), topology);
      for (const LinkNetworkConfig& before : c.links) {
        if (before.link == l.link) {
          Fail(Child(path, "link"), "link " + std::to_string(l.link[0]) + "->" +
                                        std::to_string(l.link[1]) + " is listed twice");
        }
      }
      const json* loss = Find(e, "loss");
      const json* latency = Find(e, "latency");
      const json* burst = Find(e, "burst");
      if (!loss && !latency && !burst) {
        Fail(Child(path, "loss"), "required: a link entry sets at least one of loss, latency, "
                                  "burst");
      }
      if (loss) l.loss = Probability(*loss, Child(path, "loss"));
      if (latency) l.latency = ParseLatency(*latency, Child(path, "latency"));
      if (burst) l.burst = ParseBurst(*burst, Child(path, "burst"));
      c.links.push_back(l);
    }
  }
}

std::array<int, 2> ScenarioParser::Link(const json& v, const std::string& path,
                                        const Topology& topology) const {
  List(v, path);
  if (v.size() != 2) {
    Fail(path, "expected [sender, receiver], got " + std::to_string(v.size()) + " entries");
  }
  const int lo = std::numeric_limits<int>::min(), hi = std::numeric_limits<int>::max();
  const std::array<int, 2> link{Integer(v[0], Element(path, 0), lo, hi),
                                Integer(v[1], Element(path, 1), lo, hi)};
  if (!topology.HasLink(link[0] - 1, link[1] - 1)) {
    Fail(path, "no link " + std::to_string(link[0]) + "->" + std::to_string(link[1]) +
                   " in the topology (neither an active edge nor a backup)");
  }
  return link;
}

}  // namespace usvdmpc::internal
