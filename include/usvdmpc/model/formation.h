// Generated formations, topologies and initial poses (SPEC §15 `formation`,
// `topology.generate`, `initial.near_slots`): fleets of any size up to the
// vessel cap without writing every slot, link and pose by hand. Offsets are
// in the path frame (x along the path, y to the left), the leader at (0, 0).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "usvdmpc/model/scenario.h"

namespace usvdmpc {

// The shapes `formation.shape` names.
bool IsFormationShape(const std::string& shape);
const char* FormationShapes();  // "wedge, line, column, grid, circle", for messages

// n slots `spacing` apart (the leader's slot first, at the origin):
//   wedge   rows behind the leader, row k with k + 1 slots at x = -k s,
//           y = s (k - 2j), j = 0..k (n = 6 is the paper's formation)
//   line    abreast: y = +s, -s, +2s, -2s, ... beside the leader
//   column  in line ahead: x = -s, -2s, ...
//   grid    rows of ceil(sqrt(n - 1)) slots behind the leader, centred
//   circle  on a circle through the leader with neighbouring slots s apart
std::vector<std::array<double, 2>> FormationOffsets(const std::string& shape, int n, double spacing);

// Every follower listens to the `senders` nearest slots of lower index (so
// every vessel reaches the leader) and keeps the next `backups` nearest of
// lower index as ordered backups; ties go to the lower index.
TopologyConfig NearestAheadTopology(const std::vector<std::array<double, 2>>& offsets,
                                    int senders,
                                    int backups);

// Each vessel at its slot at t = 0 (reference start + R(heading) offset) with
// heading `heading`, displaced by independent uniform errors of up to
// `spread` per axis and `heading_spread` in heading, from a stream of `seed`
// alone.
std::vector<std::array<double, 3>> PosesNearSlots(const std::vector<std::array<double, 2>>& offsets,
                                                  const ReferenceConfig& reference,
                                                  double spread,
                                                  double heading_spread,
                                                  uint64_t seed);

}  // namespace usvdmpc
