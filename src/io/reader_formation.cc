// The fleet's sections of a scenario: formation (listed or generated),
// initial poses and velocities, and the topology (listed or generated) with
// its backups.
#include "io/reader_common.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "usvdmpc/model/formation.h"
#include "usvdmpc/model/limits.h"

namespace usvdmpc::internal {

void ScenarioParser::ParseFormation(const json& v, Scenario* s) {
  CheckKeys(v, "formation", {"offsets", "shape", "n", "spacing"});
  const json* shape = FindSet(v, "shape");
  const json* n = FindSet(v, "n");
  const json* spacing = FindSet(v, "spacing");
  const json* offsets = Find(v, "offsets");
  if (shape) {
    if (offsets) Fail("formation.offsets", "give either formation.offsets or formation.shape");
    const std::string name = String(*shape, "formation.shape");
    if (!IsFormationShape(name)) {
      Fail("formation.shape", "unknown shape \"" + name + "\" (expected one of " +
                                  FormationShapes() + ")");
    }
    const int count = n ? Integer(*n, "formation.n", 1, kMaxVessels) : 6;
    const double s_m = spacing ? Positive(*spacing, "formation.spacing") : 1.0;
    s->offsets = FormationOffsets(name, count, s_m);
    generated_formation_ = true;
    return;
  }
  if (n || spacing) {
    Fail(n ? "formation.n" : "formation.spacing", "needs formation.shape (the shape to generate)");
  }
  if (!offsets) return;
  const std::string path = "formation.offsets";
  List(*offsets, path);
  if (offsets->empty()) Fail(path, "needs at least one vessel");
  if (offsets->size() > static_cast<std::size_t>(kMaxVessels)) {
    Fail(path, "at most " + std::to_string(kMaxVessels) + " vessels (the cap on vessels), got " +
                   std::to_string(offsets->size()));
  }
  s->offsets.clear();
  for (std::size_t i = 0; i < offsets->size(); ++i) {
    s->offsets.push_back(Vector<2>((*offsets)[i], Element(path, i)));
  }
}

void ScenarioParser::ParseInitial(const json* v, Scenario* s) const {
  const std::size_t n = s->offsets.size();
  const json* poses = nullptr;
  const json* velocities = nullptr;
  const json* near = nullptr;
  if (v) {
    CheckKeys(*v, "initial", {"poses", "velocities", "near_slots"});
    poses = Find(*v, "poses");
    velocities = Find(*v, "velocities");
    near = FindSet(*v, "near_slots");
  }
  if (near || (!poses && generated_formation_)) {
    // Generated: each vessel near its slot at t = 0 (exactly at it by
    // default for a generated formation).
    if (poses) Fail("initial.poses", "give either initial.poses or initial.near_slots");
    double spread = 0.0, heading = 0.0;
    uint64_t seed = 0;
    if (near) {
      CheckKeys(*near, "initial.near_slots", {"spread", "heading", "seed"});
      if (const json* x = FindSet(*near, "spread")) {
        spread = NonNegative(*x, "initial.near_slots.spread");
      }
      if (const json* x = FindSet(*near, "heading")) {
        heading = NonNegative(*x, "initial.near_slots.heading");
      }
      if (const json* x = FindSet(*near, "seed")) {
        if (!x->is_number_unsigned() && !(x->is_number_integer() && x->get<int64_t>() >= 0)) {
          Fail("initial.near_slots.seed", "expected a non-negative integer, got " + Describe(*x));
        }
        seed = x->get<uint64_t>();
      }
    }
    s->initial_poses = PosesNearSlots(s->offsets, s->reference, spread, heading, seed);
  }
  if (poses) {
    const std::string path = "initial.poses";
    List(*poses, path);
    s->initial_poses.clear();
    for (std::size_t i = 0; i < poses->size(); ++i) {
      s->initial_poses.push_back(Vector<3>((*poses)[i], Element(path, i)));
    }
  }
  if (s->initial_poses.size() != n) {
    Fail("initial.poses", "has " + std::to_string(s->initial_poses.size()) + " entries" +
                              (poses ? "" : " (the default)") +
                              ", but formation.offsets defines " + std::to_string(n) +
                              " vessels");
  }
  if (velocities) {
    const std::string path = "initial.velocities";
    if (velocities->is_string()) {
      if (velocities->get<std::string>() != "uniform") {
        Fail(path, "expected \"uniform\" or a list of [u, v, r], got " + Describe(*velocities));
      }
      s->initial_velocities.clear();
    } else {
      if (!velocities->is_array()) {
        Fail(path, "expected \"uniform\" or a list of [u, v, r], got " + Describe(*velocities));
      }
      if (velocities->size() != n) {
        Fail(path, "has " + std::to_string(velocities->size()) +
                       " entries, but formation.offsets defines " + std::to_string(n) +
                       " vessels");
      }
      s->initial_velocities.clear();
      for (std::size_t i = 0; i < n; ++i) {
        s->initial_velocities.push_back(Vector<3>((*velocities)[i], Element(path, i)));
      }
    }
  }
}

int ScenarioParser::VesselId(const json& v, const std::string& path, int first_allowed,
                             int n) const {
  if (!v.is_number()) Fail(path, "expected a vessel id, got " + Describe(v));
  // Range is reported in terms of the formation so that a shrunk formation
  // with a default topology explains itself.
  const int id =
      Integer(v, path, std::numeric_limits<int>::min(), std::numeric_limits<int>::max());
  if (id < first_allowed || id > n) {
    Fail(path, "vessel id " + std::to_string(id) + " is out of range " +
                   std::to_string(first_allowed) + ".." + std::to_string(n) +
                   " (formation.offsets defines " + std::to_string(n) + " vessels)");
  }
  return id;
}

void ScenarioParser::ParseTopology(const json* v, Scenario* s) const {
  const int n = s->num_vessels();
  const json* edges = nullptr;
  const json* backups = nullptr;
  const json* generate = nullptr;
  if (v) {
    CheckKeys(*v, "topology", {"edges", "backups", "generate"});
    edges = Find(*v, "edges");
    backups = Find(*v, "backups");
    generate = FindSet(*v, "generate");
  }
  TopologyConfig& t = s->topology;
  if (generate || (!edges && !backups && generated_formation_)) {
    // Generated: nearest slots ahead (a generated formation without a
    // topology gets 2 senders and 1 backup each).
    if (edges || backups) {
      Fail(edges ? "topology.edges" : "topology.backups",
           "give either topology.edges/backups or topology.generate");
    }
    int senders = 2, spare = 1;
    if (generate) {
      CheckKeys(*generate, "topology.generate", {"senders", "backups"});
      if (const json* x = FindSet(*generate, "senders")) {
        senders = Integer(*x, "topology.generate.senders", 1, kMaxVessels);
      }
      if (const json* x = FindSet(*generate, "backups")) {
        spare = Integer(*x, "topology.generate.backups", 0, kMaxVessels);
      }
    }
    t = NearestAheadTopology(s->offsets, senders, spare);
  }
  if (edges) {
    const std::string path = "topology.edges";
    List(*edges, path);
    t.edges.clear();
    for (std::size_t k = 0; k < edges->size(); ++k) {
      const std::string edge_path = Element(path, k);
      const json& e = (*edges)[k];
      List(e, edge_path);
      if (e.size() != 2) {
        Fail(edge_path,
             "expected [sender, receiver], got " + std::to_string(e.size()) + " entries");
      }
      t.edges.push_back({VesselId(e[0], Element(edge_path, 0), 1, n),
                         VesselId(e[1], Element(edge_path, 1), 1, n)});
    }
  }
  // Defaults are checked too: they name vessels a smaller formation lacks.
  for (std::size_t k = 0; k < t.edges.size(); ++k) {
    const std::string edge_path = Element("topology.edges", k);
    const auto& e = t.edges[k];
    for (int j = 0; j < 2; ++j) {
      if (e[j] < 1 || e[j] > n) {
        Fail(edge_path, "vessel id " + std::to_string(e[j]) + " is out of range 1.." +
                            std::to_string(n) + (edges ? "" : " (the default topology)"));
      }
    }
    if (e[0] == e[1]) Fail(edge_path, "a vessel cannot send to itself");
    for (std::size_t j = 0; j < k; ++j) {
      if (t.edges[j] == e) {
        Fail(edge_path, "duplicates " + Element("topology.edges", j) + " (" +
                            std::to_string(e[0]) + "->" + std::to_string(e[1]) + ")");
      }
    }
  }

  if (backups) {
    const std::string path = "topology.backups";
    if (!backups->is_object()) Fail(path, "expected an object, got " + Describe(*backups));
    t.backups.clear();
    for (const auto& item : backups->items()) {
      const std::string key_path = Child(path, item.key());
      const int receiver = ReceiverKey(item.key(), key_path, n);
      List(item.value(), key_path);
      std::vector<int> senders;
      for (std::size_t i = 0; i < item.value().size(); ++i) {
        senders.push_back(VesselId(item.value()[i], Element(key_path, i), 1, n));
      }
      t.backups[receiver] = senders;
    }
  }
  for (const auto& [receiver, senders] : t.backups) {
    const std::string key_path = "topology.backups." + std::to_string(receiver);
    if (receiver < 2 || receiver > n) {
      Fail(key_path, "receiver id " + std::to_string(receiver) + " is out of range 2.." +
                         std::to_string(n) + (backups ? "" : " (the default topology)"));
    }
    for (std::size_t i = 0; i < senders.size(); ++i) {
      const std::string sender_path = Element(key_path, i);
      const int b = senders[i];
      if (b < 1 || b > n) {
        Fail(sender_path, "vessel id " + std::to_string(b) + " is out of range 1.." +
                              std::to_string(n) + (backups ? "" : " (the default topology)"));
      }
      if (b == receiver) Fail(sender_path, "a vessel cannot be its own backup");
      if (std::find(senders.begin(), senders.begin() + i, b) != senders.begin() + i) {
        Fail(sender_path, "backup sender " + std::to_string(b) + " is listed twice");
      }
      const std::array<int, 2> edge{b, receiver};
      if (std::find(t.edges.begin(), t.edges.end(), edge) != t.edges.end()) {
        Fail(sender_path,
             std::to_string(b) + "->" + std::to_string(receiver) + " is already an active edge");
      }
    }
  }

  const std::string cut_off = FindCutOffVessel(BuildTopology(t, n));
  if (!cut_off.empty()) Fail("topology", cut_off);
}

// Backup keys are receiver ids written in plain decimal ("4", not "04").
int ScenarioParser::ReceiverKey(const std::string& key, const std::string& path, int n) const {
  const bool decimal =
      !key.empty() && key.size() <= 6 && key[0] != '0' &&
      std::all_of(key.begin(), key.end(), [](char c) { return c >= '0' && c <= '9'; });
  if (!decimal) Fail(path, "a backup key must be a receiver id in decimal, got \"" + key + "\"");
  const int id = std::stoi(key);
  if (id < 2 || id > n) {
    Fail(path, "receiver id " + key + " is out of range 2.." + std::to_string(n) +
                   " (the leader has no backups)");
  }
  return id;
}

}  // namespace usvdmpc::internal
