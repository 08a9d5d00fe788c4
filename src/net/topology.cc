#include "usvdmpc/net/topology.h"

#include <algorithm>
#include <deque>
#include <stdexcept>
#include <string>
#include <vector>

namespace usvdmpc {
namespace {

bool Contains(const std::vector<int>& list, int value) {
  return std::find(list.begin(), list.end(), value) != list.end();
}

int ToIndex(int id, int num_vessels, const char* what) {
  if (id < 1 || id > num_vessels) {
    // The loader range-checks ids; reaching this is a programming error.
    throw std::invalid_argument(std::string("BuildTopology: ") + what + " id " +
                                std::to_string(id) + " outside 1.." + std::to_string(num_vessels));
  }
  return id - 1;
}

// Index of the lowest-numbered vessel that information from the leader
// (vessel 0) cannot reach along sender -> receiver edges, or -1 if all are
// reached. `senders[r]` lists whom r listens to.
int FirstUnreachable(const std::vector<std::vector<int>>& senders) {
  const int n = static_cast<int>(senders.size());
  if (n == 0) return -1;
  std::vector<std::vector<int>> out(n);
  for (int r = 0; r < n; ++r) {
    for (int s : senders[r]) out[s].push_back(r);
  }
  std::vector<bool> reached(n, false);
  std::deque<int> frontier{0};
  reached[0] = true;
  while (!frontier.empty()) {
    const int v = frontier.front();
    frontier.pop_front();
    for (int w : out[v]) {
      if (!reached[w]) {
        reached[w] = true;
        frontier.push_back(w);
      }
    }
  }
  for (int v = 0; v < n; ++v) {
    if (!reached[v]) return v;
  }
  return -1;
}

std::string LinkName(int sender, int receiver) {
  return std::to_string(sender + 1) + "->" + std::to_string(receiver + 1);
}

}  // namespace

bool Topology::HasLink(int sender, int receiver) const {
  if (receiver < 0 || receiver >= num_vessels || sender < 0 || sender >= num_vessels) {
    return false;
  }
  return Contains(senders[receiver], sender) || Contains(backups[receiver], sender);
}

Topology BuildTopology(const TopologyConfig& config, int num_vessels) {
  Topology topology;
  topology.num_vessels = num_vessels;
  topology.senders.assign(num_vessels, {});
  topology.backups.assign(num_vessels, {});
  topology.receivers.assign(num_vessels, {});
  for (const auto& edge : config.edges) {
    const int s = ToIndex(edge[0], num_vessels, "sender");
    const int r = ToIndex(edge[1], num_vessels, "receiver");
    topology.senders[r].push_back(s);
    topology.receivers[s].push_back(r);
  }
  for (const auto& [receiver_id, backup_ids] : config.backups) {
    const int r = ToIndex(receiver_id, num_vessels, "backup receiver");
    for (int sender_id : backup_ids) {
      const int s = ToIndex(sender_id, num_vessels, "backup sender");
      topology.backups[r].push_back(s);
      // Senders transmit on backup links too (SPEC §6.2 step 5), so the
      // receiver list covers both kinds.
      topology.receivers[s].push_back(r);
    }
  }
  for (auto& list : topology.receivers) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  return topology;
}

std::string FindCutOffVessel(const Topology& topology) {
  const auto& normal = topology.senders;
  if (const int v = FirstUnreachable(normal); v >= 0) {
    return "vessel " + std::to_string(v + 1) + " cannot reach the leader in the normal topology";
  }

  // A receiver switches to a backup only when it has no healthy active sender
  // left (SPEC §8.2), so a backup replaces all of its senders. Any backup may
  // end up active (the earlier ones can be declared failed), hence each one.
  const int n = static_cast<int>(normal.size());
  for (int r = 0; r < n; ++r) {
    for (int b : topology.backups[r]) {
      auto switched = normal;
      switched[r] = {b};
      if (const int v = FirstUnreachable(switched); v >= 0) {
        return "vessel " + std::to_string(v + 1) + " cannot reach the leader with backup " +
               LinkName(b, r) + " applied";
      }
    }
  }

  // Several receivers may switch at once, e.g. when one sender misbehaves on
  // all of its links.
  auto switched = normal;
  std::string applied;
  int num_switched = 0;
  for (int r = 0; r < n; ++r) {
    if (topology.backups[r].empty()) continue;
    switched[r] = {topology.backups[r].front()};
    applied += (applied.empty() ? "" : ", ") + LinkName(topology.backups[r].front(), r);
    ++num_switched;
  }
  if (num_switched > 1) {
    if (const int v = FirstUnreachable(switched); v >= 0) {
      return "vessel " + std::to_string(v + 1) +
             " cannot reach the leader with every receiver's first backup applied together (" +
             applied + ")";
    }
  }
  return "";
}

}  // namespace usvdmpc
