// Monte Carlo sweeps (SPEC §12): sweep files, cells, per-trial draws with
// common random numbers, validation and replay. Running is sweep_runner.h,
// the summary and trial lines summary.h.
//
// A sweep is the union of its grids' Cartesian products (the cells; `grid`
// is one object or a list of them) times `trials` trial indices
// k = 0…trials−1. Trial k of cell c runs the scenario document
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
// grid[1]["pv.cusum.threshold"][0], random["faults[0].start"].uniform_int[1].
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "usvdmpc/model/scenario.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc {

// Limits that keep a mistyped sweep from asking for absurd work or memory
// (a sweep beyond them is bad input, never silently cut).
inline constexpr int kMaxTrialsPerCell = 10'000'000;
inline constexpr long long kMaxCells = 1'000'000;
inline constexpr long long kMaxTotalTrials = 100'000'000;

// One grid key: a scenario path and the values the cells take there.
struct GridAxis {
  std::string path;
  std::vector<nlohmann::json> values;
};

enum class DrawKind { kUniform, kUniformInt, kNormal, kChoice, kEdges };

// The draw's key in a sweep or search file: "uniform", "uniform_int",
// "normal", "choice" (edges too: {"choice": "edges"}).
const char* DrawKindName(DrawKind kind);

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

// One object of `grid`: its axes in file order, the last varying fastest.
struct SubGrid {
  std::vector<GridAxis> axes;
  long long cells = 1;
};

// Optional sequential stopping (`stop`): a cell stops drawing trials once the
// Wilson 95% interval of `rate` is at most `ci_width` wide, checked after
// every `every` trials in index order; `trials` is the cap.
struct StopRule {
  std::string rate;  // success, detection, late_detection, false_alarm
  double ci_width = 0.0;
  int every = 50;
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
  // The cells: sub-grid 0's product first, then sub-grid 1's, … A sweep
  // without `grid` has one sub-grid without axes (one cell).
  std::vector<SubGrid> grids;
  bool grid_is_list = false;  // `grid` was a list (locations grid[i]["…"])
  // Every grid path of every sub-grid (first appearance order), and the
  // base scenario's value at each (its file's, else the default; null when
  // neither has one): a cell's params hold all of them.
  std::vector<std::string> param_keys;
  nlohmann::json param_defaults = nlohmann::json::object();
  std::vector<DrawSpec> random;  // in file order: draw i uses substream i
  std::optional<StopRule> stop;
};

// Pieces of the sweep file that other designs share (search.h).
//
// One draw object ({"uniform": [a, b]}, {"uniform_int": [a, b]},
// {"normal": [mean, std]}, {"choice": [...]}, {"choice": "edges"}) for the
// scenario path `path`, named `location` in errors (random["…"], box["…"]);
// `base` gives the edges. Throws InputError naming `source`.
DrawSpec ParseDrawSpec(const std::string& path,
                       const std::string& location,
                       const nlohmann::ordered_json& draw,
                       const nlohmann::json& base,
                       const std::string& source);

// A `scenario` key: a file path (relative to `base_dir` unless absolute) or
// an inline object; sets the document and the file it came from (`source`
// for an inline one). Throws InputError naming `source` and "scenario".
void ParseBaseScenario(const nlohmann::ordered_json& value,
                       const std::string& source,
                       const std::string& base_dir,
                       nlohmann::json* base,
                       std::string* base_source);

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

// {"<grid path>": value, …} of a cell over every sub-grid's keys (the base
// value where the cell's own sub-grid does not set a key).
nlohmann::json CellParams(const SweepSpec& spec, long long cell);

// Where a cell sits: its sub-grid and the index of each axis's value.
struct CellLocation {
  size_t grid = 0;
  std::vector<size_t> coordinates;
};
CellLocation LocateCell(const SweepSpec& spec, long long cell);

// A hash of everything that decides the sweep's trials but their number:
// seed, base document, grids, draws and stopping rule (FNV-1a 64 of their
// canonical JSON, in hexadecimal). Resume and merge compare it.
std::string SweepHash(const SweepSpec& spec);

// The base document with the cell's grid values applied in key order.
nlohmann::json CellDocument(const SweepSpec& spec, long long cell);

// The values drawn for trial k, one per `random` key in order: they depend on
// (seed, k, key index) only, never on the cell.
// {"choice": "edges"} draws from `edges` when given (a cell's own links),
// else from the base scenario's.
std::vector<nlohmann::json> DrawValues(const SweepSpec& spec,
                                       uint64_t trial,
                                       const std::vector<nlohmann::json>* edges = nullptr);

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

// --- Replay ----------------------------------------------------------------

struct ReplayTrial {
  Scenario scenario;
  TrialOptions options;     // seed and trial index of the line
  nlohmann::json document;  // the scenario document, after `sets`
};

// Rebuilds the trial of one trials.jsonl line, applying `sets` (PATH=VALUE)
// to its scenario document; `source` names the line in errors (FILE:LINE).
// Throws InputError.
ReplayTrial ReplayFromLine(const std::string& text,
                           const std::string& source,
                           const std::vector<std::string>& sets = {});

// Rebuilds trial `line` (1-based) of a trials.jsonl file (ReplayFromLine).
ReplayTrial LoadReplay(const std::string& file,
                       long long line,
                       const std::vector<std::string>& sets = {});

}  // namespace usvdmpc
