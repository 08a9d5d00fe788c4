// The outputs of a sweep (SPEC §13): the usvdmpc.summary/2 document with its
// per-detector ROC curves, the usvdmpc.trial/2 lines of trials.jsonl, and a
// few lines for the terminal.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "usvdmpc/mc/accumulator.h"
#include "usvdmpc/mc/sweep.h"
#include "usvdmpc/mc/sweep_runner.h"

namespace usvdmpc {

inline constexpr const char* kSummarySchema = "usvdmpc.summary/2";
inline constexpr const char* kTrialSchema = "usvdmpc.trial/2";

// How the run went, for `meta`.
struct SweepRunInfo {
  int threads = 1;
  long long trials_run = 0;      // in this process
  long long trials_resumed = 0;  // taken from an earlier trials.jsonl
  double wall_seconds = 0.0;
  bool complete = true;
  Shard shard;
  int ranks = 1;  // MPI ranks (1: one process)
};

// usvdmpc.summary/2: `schema`, `complete`, `meta` (build, run and the sweep
// hash), `sweep` (as given), `cells[]` (params, detector, statistics and the
// mergeable `state`) and `roc`.
nlohmann::json SweepSummaryJson(const SweepSpec& spec,
                                const std::vector<CellAccumulator>& cells,
                                const std::vector<bool>& stopped_by_rule,
                                const SweepRunInfo& info);

// The cell entry: params, detector (null without post-verification),
// faults_per_trial, statistics, stopped_by_rule and state.
nlohmann::json CellSummaryJson(const SweepSpec& spec,
                               long long cell,
                               const CellAccumulator& acc,
                               bool stopped_by_rule);

// ROC curves from a summary's cells (SPEC §13): one per detector and
// combination of the other params, over the detector's threshold key, when
// that key is a grid key. False-alarm rates come from the fault-free twin
// cell (params equal but for `faults`, no fault) where there is one, else
// from the faulty cell itself. Each curve has the trapezoid area under it,
// anchored at (0, 0) and (1, 1), and the operating points with the highest
// detection rate at false-alarm rates <= 1% and <= 5% (point estimates).
nlohmann::json RocCurves(const nlohmann::json& cells);

// The trials.jsonl lines (usvdmpc.trial/2) of one sweep: sweep file and
// hash, cell, params, trial, seed, draws, status, metrics, solver totals and
// the trial's scenario document, which with seed and trial is all a replay
// needs. The sweep hash is computed once, here, not for every line.
class TrialLineWriter {
 public:
  // Keeps a reference to `spec`, which must outlive the writer.
  explicit TrialLineWriter(const SweepSpec& spec);
  nlohmann::ordered_json Line(const TrialRecord& record) const;
  const std::string& sweep_hash() const { return hash_; }

 private:
  const SweepSpec& spec_;
  std::string hash_;
};

// One line alone: TrialLineWriter(spec).Line(record).
nlohmann::ordered_json TrialLineJson(const SweepSpec& spec, const TrialRecord& record);

// A few lines for the terminal.
std::string SweepSummaryText(const nlohmann::json& summary);

// Joins the summaries of the shards of one sweep (`usvdmpc sweep --shard
// K/N`): their cells' states are merged exactly, and statistics and ROC are
// recomputed from them, so the result equals the unsharded summary (`meta`
// and solve times aside). Refuses (InputError naming the file and path)
// summaries of different sweeps (hash, trials, cells) and shards that
// overlap (the same K twice, different N, or an unsharded summary).
nlohmann::json MergeSummaries(const std::vector<nlohmann::json>& summaries,
                              const std::vector<std::string>& sources);

// A trial record as JSON (status, error, metrics, solver totals; no
// scenario) and back: what resume reads from trial lines and what MPI ranks
// send. TrialRecordFromJson throws InputError naming `source`.
nlohmann::ordered_json TrialRecordJson(const TrialRecord& record);
TrialRecord TrialRecordFromJson(const nlohmann::json& line, const std::string& source);

// TrialMetrics back from a line's `metrics` (exact: doubles round-trip).
// Throws InputError naming `source` and the path.
TrialMetrics TrialMetricsFromJson(const nlohmann::json& metrics, const std::string& source);

}  // namespace usvdmpc
