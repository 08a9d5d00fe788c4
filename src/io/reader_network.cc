// The detectors' and the network's sections of a scenario: pv, and network
// with its latency, bursts and per-link conditions.
#include "io/reader_common.h"

#include <array>
#include <limits>
#include <string>

namespace usvdmpc::internal {

void ScenarioParser::ParsePv(const json& v, PvConfig* pv) const {
  CheckKeys(v, "pv",
            {"sigma", "gain", "residual", "detector", "drop_timeout", "cusum", "window"});
  if (const json* x = Find(v, "sigma")) pv->sigma = Positive(*x, "pv.sigma");
  if (const json* x = Find(v, "gain")) pv->gain = NonNegative(*x, "pv.gain");
  if (const json* x = Find(v, "residual")) pv->residual = Enum(*x, "pv.residual", kResiduals);
  if (const json* x = Find(v, "detector")) pv->detector = Enum(*x, "pv.detector", kDetectors);
  if (const json* x = Find(v, "drop_timeout")) {
    pv->drop_timeout = Integer(*x, "pv.drop_timeout", 1, std::numeric_limits<int>::max());
  }
  if (const json* c = Find(v, "cusum")) {
    CheckKeys(*c, "pv.cusum", {"drift", "threshold"});
    if (const json* x = Find(*c, "drift")) pv->cusum.drift = NonNegative(*x, "pv.cusum.drift");
    if (const json* x = Find(*c, "threshold")) {
      pv->cusum.threshold = Positive(*x, "pv.cusum.threshold");
    }
  }
  if (const json* w = Find(v, "window")) {
    CheckKeys(*w, "pv.window", {"length", "threshold"});
    if (const json* x = Find(*w, "length")) {
      pv->window.length = Integer(*x, "pv.window.length", 1, kMaxDetectorWindow);
    }
    if (const json* x = Find(*w, "threshold")) {
      pv->window.threshold = Positive(*x, "pv.window.threshold");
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
