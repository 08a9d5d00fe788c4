#include "usvdmpc/agent/events.h"

#include "usvdmpc/model/solve_status.h"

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

const char* ToString(SolveStatus s) {
  switch (s) {
    case SolveStatus::kConverged:
      return "converged";
    case SolveStatus::kNoConvergence:
      return "no_convergence";
    case SolveStatus::kFailure:
      return "failure";
  }
  return "unknown";
}

}  // namespace usvdmpc
