// What happened during a trial (SPEC §13 `events[]`), as typed records.
#pragma once

#include <limits>
#include <vector>

namespace usvdmpc {

enum class EventType {
  kFaultStart,          // fault
  kFaultEnd,            // fault
  kLinkDeclaredFailed,  // sender, receiver, residual, statistic (NaN: missing messages)
  kBackupActivated,     // sender, receiver
  kIsolated,            // vessel
  kSolverFailure,       // vessel, layer
};
const char* ToString(EventType type);

enum class Layer { kUpper, kLower };
const char* ToString(Layer layer);

struct Event {
  EventType type = EventType::kFaultStart;
  int step = 0;
  int fault = -1;    // fault index (0-based, as in the scenario's list)
  int sender = 0;    // 1-based, 0 = none
  int receiver = 0;  // 1-based
  int vessel = 0;    // 1-based
  Layer layer = Layer::kUpper;
  // The residual r_ij of the discarded message and the detector's
  // statistic it tripped (r, the CUSUM g or the window sum); both NaN for
  // missing messages (drop timeout).
  double residual = std::numeric_limits<double>::quiet_NaN();
  double statistic = std::numeric_limits<double>::quiet_NaN();
};

using EventLog = std::vector<Event>;

}  // namespace usvdmpc
