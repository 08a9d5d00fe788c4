// What happened during a trial (SPEC §13 `events[]`), as typed records, and
// the declarations the metrics read.
//
// Vessels are 0-based indices here (model/vessel_id.h); the run document's
// 1-based ids are written by io/run_output.cc.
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
  int fault = -1;     // fault index (0-based, as in the scenario's list)
  int sender = -1;    // 0-based, -1 = none
  int receiver = -1;  // 0-based, -1 = none
  int vessel = -1;    // 0-based, -1 = none
  Layer layer = Layer::kUpper;
  // The residual r_ij of the discarded message and the detector's
  // statistic it tripped (r, the CUSUM g or the window sum); both NaN for
  // missing messages (drop timeout).
  double residual = std::numeric_limits<double>::quiet_NaN();
  double statistic = std::numeric_limits<double>::quiet_NaN();
};

using EventLog = std::vector<Event>;

// Receiver `receiver` declared its link from `sender` failed at `step`
// (SPEC §8.2; both 0-based). The controller reports it to its caller, which
// logs it as a link_declared_failed event and hands it to the metrics
// (sim/metrics.h), which match it against the links the faults corrupt.
struct Declaration {
  int step = 0;
  int sender = 0;
  int receiver = 0;
  // As in Event: the residual of the discarded message and the statistic
  // it tripped; both NaN for missing messages (drop timeout).
  double residual = std::numeric_limits<double>::quiet_NaN();
  double statistic = std::numeric_limits<double>::quiet_NaN();
};

// The link_declared_failed event of a declaration.
Event DeclarationEvent(const Declaration& d);

}  // namespace usvdmpc
