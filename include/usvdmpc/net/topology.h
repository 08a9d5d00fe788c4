// Communication topology with backups (SPEC §6.1). Internally 0-based indices;
// files and outputs use 1-based ids.
#pragma once

#include <string>
#include <vector>

#include "usvdmpc/model/scenario.h"

namespace usvdmpc {

struct Topology {
  int num_vessels = 0;
  std::vector<std::vector<int>> senders;  // per receiver: active senders
  std::vector<std::vector<int>> backups;  // per receiver: ordered backups
  std::vector<std::vector<int>> receivers;  // per sender: active and backup receivers

  // An edge sender -> receiver that exists, active or backup.
  bool HasLink(int sender, int receiver) const;
};

// Builds the 0-based topology; assumes ids were range-checked.
Topology BuildTopology(const TopologyConfig& config, int num_vessels);

// Returns "" when every follower reaches the leader (vessel 0) in the normal
// graph, with each backup link applied alone (replacing that receiver's
// senders) and with every receiver's first backup applied together. Otherwise
// describes the first configuration that leaves a vessel cut off, naming it by
// its 1-based id.
std::string FindCutOffVessel(const Topology& topology);

}  // namespace usvdmpc
