#include "usvdmpc/agent/events.h"

namespace usvdmpc {

// The spellings of SPEC §13.
const char* ToString(EventType type) {
  switch (type) {
    case EventType::kFaultStart:
      return "fault_start";
    case EventType::kFaultEnd:
      return "fault_end";
    case EventType::kLinkDeclaredFailed:
      return "link_declared_failed";
    case EventType::kBackupActivated:
      return "backup_activated";
    case EventType::kIsolated:
      return "isolated";
    case EventType::kSolverFailure:
      return "solver_failure";
  }
  return "unknown";
}

Event DeclarationEvent(const Declaration& d) {
  Event e;
  e.type = EventType::kLinkDeclaredFailed;
  e.step = d.step;
  e.sender = d.sender;
  e.receiver = d.receiver;
  e.residual = d.residual;
  e.statistic = d.statistic;
  return e;
}

const char* ToString(Layer layer) { return layer == Layer::kUpper ? "upper" : "lower"; }

}  // namespace usvdmpc
