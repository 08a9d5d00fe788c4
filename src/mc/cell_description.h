// What a sweep's cell is, typed and computed once per cell from its resolved
// scenario: the summary writes it into the cell's entry (`detector`,
// `faults_per_trial`, `length_unit`), the ROC curves group cells by its
// detector and threshold key, and the CSV export reads it back from a
// summary file.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "usvdmpc/mc/sweep.h"
#include "usvdmpc/model/scenario.h"

namespace usvdmpc {

struct CellDescription {
  // The algorithm the cell's trials ran; none when a draw chooses it per
  // trial.
  std::optional<Algorithm> algorithm;
  // The detector they ran: none without post-verification, or when a draw
  // chooses the algorithm or the detector per trial.
  std::optional<DetectorKind> detector;
  // The detector's threshold in the cell's scenario (with detector).
  std::optional<double> threshold;
  long long faults_per_trial = 0;
  std::vector<FaultType> fault_types;  // of the cell's faults, in order
  std::string length_unit = "L";       // the unit of the cell's lengths

  // The scenario path of the detector's threshold, the key its ROC runs
  // over; null without a detector.
  const char* threshold_key() const;
};

// From the cell's scenario as the reader resolves it (defaults, vessel
// preset). A cell document that is valid only with its draws (SweepSpec's
// ValidateSweep probes it so) is resolved as trial 0 draws it; one that is
// not valid even so is described by its fault list alone.
CellDescription DescribeCell(const SweepSpec& spec, long long cell);

// The description's part of a summary cell: `detector` (null without one),
// `faults_per_trial` and `length_unit`; and back, for summaries read from a
// file (algorithm, threshold and fault types are not written, and read back
// empty; an unknown detector name reads as none).
void WriteCellDescription(const CellDescription& description, nlohmann::json* cell);
CellDescription CellDescriptionFromJson(const nlohmann::json& cell);

}  // namespace usvdmpc
