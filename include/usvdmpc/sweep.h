// Monte Carlo sweeps (SPEC §12, §13): sweep files, cells, per-trial draws
// with common random numbers, the OpenMP runner and the usvdmpc.summary/1
// document.
//
// A sweep is the Cartesian product of its `grid` (the cells) times `trials`
// trial indices k = 0…trials−1. Trial k of cell c runs the scenario document
//
//   base ⊕ grid values of c ⊕ draws of k,
//
// the draws coming from Rng(seed, k, kDraws, i) for the i-th `random` key, and
// the trial itself from TrialOptions{seed, k}: so trial k meets the same
// draws, gusts and link noise in every cell (paired comparisons), and nothing
// depends on threads, scheduling or which trials run.
//
// JSON paths in error messages quote the scenario path as a key, because it
// contains dots and brackets itself: grid["pv.sigma"][2],
// random["faults[0].start"].uniform_int[1].
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "usvdmpc/metrics.h"
#include "usvdmpc/progress.h"
#include "usvdmpc/scenario.h"
#include "usvdmpc/simulation.h"
#include "usvdmpc/statistics.h"

namespace usvdmpc {

// One grid key: a scenario path and the values the cells take there.
struct GridAxis {
  std::string path;
  std::vector<nlohmann::json> values;
};

enum class DrawKind { kUniform, kUniformInt, kNormal, kChoice, kEdges };

// One `random` key.
struct DrawSpec {
  std::string path;
  DrawKind kind = DrawKind::kUniform;
  double a = 0.0, b = 0.0;  // uniform [a, b]; normal [mean, std]
  int64_t lo = 0, hi = 0;   // uniform_int [lo, hi], inclusive
  // choice: the list as given; edges: the base scenario's normal-topology
  // links [sender, receiver].
  std::vector<nlohmann::json> choices;
};

struct SweepSpec {
  std::string source;       // the sweep file as named, for messages
  std::string file_path;    // its absolute path ("" for an inline sweep)
  nlohmann::json as_given;  // the document, echoed in the summary's `sweep`
  std::string name, description;
  nlohmann::json base;      // the base scenario document
  std::string base_source;  // its file, or the sweep file for an inline base
  uint64_t seed = 0;
  int trials = 1;
  std::vector<GridAxis> grid;    // in file order, the last varying fastest
  std::vector<DrawSpec> random;  // in file order: draw i uses substream i
};

// True for a document that looks like a sweep rather than a scenario: an
// object with any of the top-level keys `grid`, `random`, `trials`,
// `scenario`, `seed` (none of them is a scenario key).
bool LooksLikeSweep(const nlohmann::json& doc);

// Parses and checks the sweep's own structure (keys, types, draw shapes,
// scenario paths), reading the base scenario document. `ordered` keeps the
// file's key order, which fixes the cell order and the draw substreams.
// Relative base paths are resolved against `base_dir`. Throws InputError.
SweepSpec SweepFromJson(const nlohmann::ordered_json& doc,
                        const std::string& source,
                        const std::string& base_dir);

// Reads a sweep file (SweepFromJson with the file's directory as base_dir).
SweepSpec LoadSweep(const std::string& file);

// Checks every cell's scenario and, per cell, every draw at its bounds (its
// midpoint, each choice) with the other draws at their typical values, so
// that a sweep fails before any trial runs. Throws InputError naming the
// sweep file and the grid or random key. A combination of independent draws
// that is invalid only jointly (e.g. a drawn end before a drawn start) is not
// caught here: such trials are counted as invalid_trials when they occur.
void ValidateSweep(const SweepSpec& spec);

long long CellCount(const SweepSpec& spec);
long long TotalTrials(const SweepSpec& spec);

// {"<grid path>": value, …} of a cell (cell-major index, last key fastest).
nlohmann::json CellParams(const SweepSpec& spec, long long cell);

// The base document with the cell's grid values applied in key order.
nlohmann::json CellDocument(const SweepSpec& spec, long long cell);

// The values drawn for trial k, one per `random` key in order: they depend on
// (seed, k, key index) only, never on the cell.
std::vector<nlohmann::json> DrawValues(const SweepSpec& spec, uint64_t trial);

// The scenario document of (cell, trial) and what was drawn for it.
//
// A draw below faults[j] is not applied in a cell whose grid value for the
// path `faults` has j or fewer faults: this is how a grid switches a fault
// off ("faults": [[], [{…}]]) while the same draws stay in place for the cells
// that have it. Its value is still drawn and reported.
struct TrialDocument {
  nlohmann::json scenario;
  nlohmann::json draws = nlohmann::json::object();  // path -> drawn value
  std::vector<std::string> not_applied;             // paths skipped by the rule above
};
TrialDocument MakeTrialDocument(const SweepSpec& spec, long long cell, uint64_t trial);

// --- Running ---------------------------------------------------------------

enum class TrialStatus {
  kNotRun,     // not in the subset asked for
  kCompleted,  // ran; metrics valid
  kInvalid,    // its drawn scenario failed validation; not run
  kFailed,     // an exception escaped the trial (an internal error)
};
const char* ToString(TrialStatus s);

struct LayerTotals {
  long long solves = 0;
  long long iterations = 0;
  long long failures = 0;
  long long not_converged = 0;
};

// What a sweep keeps of one trial (the time series are dropped; solve times
// go into the cell's histograms).
struct SweepTrialRecord {
  TrialStatus status = TrialStatus::kNotRun;
  std::string error;  // kInvalid / kFailed
  TrialMetrics metrics;
  LayerTotals upper, lower;
};

struct SweepRunOptions {
  int threads = 0;  // 0: OpenMP's default
  ProgressReporter::Mode progress = ProgressReporter::Mode::kNone;
  // Flat indices cell·trials + k to run, in this order; empty runs all of
  // them in index order. For tests of order independence and for splitting.
  std::vector<long long> only;
};

struct SweepResult {
  long long cells = 0;
  int trials_per_cell = 0;
  std::vector<SweepTrialRecord> trials;                      // index cell·trials_per_cell + k
  std::vector<LogHistogram> upper_solve_us, lower_solve_us;  // per cell
  int threads = 1;
  long long trials_run = 0;
  double wall_seconds = 0.0;
};

// Runs the trials in parallel (OpenMP, dynamic schedule, one TrialWorkspace
// per thread). Never throws for a trial's sake: an invalid drawn scenario or
// an exception inside a trial is recorded in that trial's record.
SweepResult RunSweep(const SweepSpec& spec, const SweepRunOptions& options = {});

// --- Output ----------------------------------------------------------------

// usvdmpc.summary/1 (SPEC §13), with statistics taken in index order.
nlohmann::json SweepSummaryJson(const SweepSpec& spec, const SweepResult& result);

// Per-cell statistics (the entries of `cells[]`).
nlohmann::json CellSummaryJson(const SweepSpec& spec, const SweepResult& result, long long cell);

// One trials.jsonl line (usvdmpc.trial/1): cell, params, trial, seed, draws,
// status, metrics, solver totals and the trial's scenario document, which
// with seed and trial is all a replay needs.
nlohmann::ordered_json TrialLineJson(const SweepSpec& spec,
                                     const SweepResult& result,
                                     long long index);

// All trials that ran, one line each in index order, written atomically.
void WriteTrialsJsonl(const std::string& file, const SweepSpec& spec, const SweepResult& result);

// A few lines for the terminal.
std::string SweepSummaryText(const nlohmann::json& summary);

// --- Replay ----------------------------------------------------------------

struct ReplayTrial {
  Scenario scenario;
  TrialOptions options;     // seed and trial index of the line
  nlohmann::json document;  // the scenario document, after `sets`
};

// Rebuilds trial `line` (1-based) of a trials.jsonl file, applying `sets`
// (PATH=VALUE) to its scenario document. Throws InputError.
ReplayTrial LoadReplay(const std::string& file,
                       long long line,
                       const std::vector<std::string>& sets = {});

}  // namespace usvdmpc
