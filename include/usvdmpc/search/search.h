// Worst-case search (`usvdmpc search`): the point of a box of scenario values
// (a fault's link, onset, magnitude, direction, type…) that drives one of the
// robustness scores (metrics.h RobustnessScores) to its extreme, found by a
// derivative-free optimiser (NLopt: a global method, then a local one) and,
// at the same budget of trials, by random search, the baseline it must beat.
//
// A search file has a base scenario (as sweeps take it), a `box` of scenario
// paths written as sweep draw objects (uniform, uniform_int, choice, choice:
// "edges"), an objective (a score, minimised or maximised), a budget of trials
// per method, R replications per point, a seed and the optimiser's settings.
//
// How the keys are searched, honestly:
//   - uniform [a, b]: a coordinate u in [0, 1], x = a + u (b - a);
//   - uniform_int [lo, hi]: u in [0, 1] over hi - lo + 1 equal cells, x the
//     cell's integer (rounding inside the objective: the optimiser sees a
//     piecewise-constant axis, never a fractional value);
//   - choice and edges: never a coordinate. Every combination of the choice
//     keys' values is an arm; the global phase races the arms by successive
//     halving (each round the surviving arms get an equal share and the
//     better half go on), so no order is imposed on categories; the local
//     phase refines the best arms with their choices fixed.
// A point is evaluated on trials 0…R-1 of the common random numbers (SPEC
// §12: the same gusts and link noise for every point), in parallel; its value
// is the mean or the worst of the R scores. Points already evaluated (the same
// values after rounding) are taken from a cache and cost nothing, for both
// methods. Budget: `budget` trials per method, i.e. budget / R distinct points.
//
// Random search draws point k from Rng(seed, k, kDraws, i) for box key i,
// exactly what a sweep with `random` = the box and the same seed draws for
// its trial k, skipping points it has already evaluated.
//
// Determinism: NLopt is seeded with nlopt_srand from (seed, phase, round,
// arm) before each run; a point's trials depend on (seed, r) alone; arms of a
// round run in parallel, each on its own budget, and evaluations are numbered
// round by round in arm order. So the result does not depend on --threads.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "usvdmpc/mc/accumulator.h"
#include "usvdmpc/sim/metrics.h"
#include "usvdmpc/mc/sweep.h"

namespace usvdmpc {

inline constexpr const char* kSearchSchema = "usvdmpc.search/1";
inline constexpr const char* kSearchHistorySchema = "usvdmpc.search_history/1";

// Limits that keep a mistyped search from asking for absurd work.
inline constexpr long long kMaxSearchBudget = 10'000'000;
inline constexpr int kMaxReplications = 10'000;
inline constexpr long long kMaxArms = 4096;

enum class Sense { kMinimize, kMaximize };
enum class Aggregate { kMean, kWorst };
const char* ToString(Sense s);
const char* ToString(Aggregate a);

struct SearchObjective {
  ScoreKind score = ScoreKind::kStealthMargin;
  Sense sense = Sense::kMinimize;
  // A point's value over its R replications: their mean, or their worst (the
  // smallest when minimising, the largest when maximising).
  Aggregate aggregate = Aggregate::kMean;
};

// NLopt algorithm names accepted in `optimizer.global` / `optimizer.local`.
inline constexpr const char* kGlobalAlgorithms[] = {"crs2_lm", "isres", "esch", "direct_l"};
inline constexpr const char* kLocalAlgorithms[] = {"sbplx", "neldermead", "bobyqa", "cobyla"};

struct OptimizerSpec {
  std::string global = "crs2_lm";
  std::string local = "sbplx";
  double global_fraction = 0.5;  // share of the points for the global phase
  int local_arms = 2;            // best arms the local phase refines, in turn
  double local_step = 0.1;       // initial step of the local method (box = 1)
};

struct SearchSpec {
  std::string source;       // the search file as named, for messages
  std::string file_path;    // its absolute path ("" for an inline one)
  nlohmann::json as_given;  // the document, echoed in the result
  std::string name, description;
  nlohmann::json base;        // the base scenario document
  std::string base_source;    // its file, or the search file for an inline base
  std::vector<DrawSpec> box;  // in file order (kinds: uniform, uniform_int, choice, edges)
  SearchObjective objective;
  long long budget = 0;  // trials per method
  int replications = 1;  // R
  uint64_t seed = 0;
  OptimizerSpec optimizer;
  // Command-line overrides (usvdmpc search --set, --seed), echoed in the
  // result beside the file as given.
  std::vector<std::string> sets;  // PATH=VALUE, applied to the base scenario
  bool seed_overridden = false;

  long long points() const { return budget / replications; }
  // Number of arms: the product of the choice keys' sizes (1 without one).
  long long arms() const;
};

// True for a document that looks like a search rather than a sweep or a
// scenario: an object with `box`, `objective` or `budget`.
bool LooksLikeSearch(const nlohmann::json& doc);

// Parses and checks the search's structure; `ordered` keeps the box's key
// order (coordinates and random substreams). `sets` (PATH=VALUE) change the
// base scenario before the box is read (so {"choice": "edges"} sees their
// topology). Throws InputError naming the JSON path:
// box["faults[0].start"].uniform_int[1], objective.score, …
SearchSpec SearchFromJson(const nlohmann::ordered_json& doc,
                          const std::string& source,
                          const std::string& base_dir,
                          const std::vector<std::string>& sets = {});
SearchSpec LoadSearch(const std::string& file, const std::vector<std::string>& sets = {});

// Checks the base scenario with every box key at each of its bounds and
// choices, the others at their midpoints (as ValidateSweep), so that a search
// fails before any trial. Throws InputError naming the box key.
void ValidateSearch(const SearchSpec& spec);

// The scenario document of a point (one value per box key, in box order).
nlohmann::json SearchPointDocument(const SearchSpec& spec,
                                   const std::vector<nlohmann::json>& values);

// {"<box path>": value, …} of a point.
nlohmann::json SearchPointJson(const SearchSpec& spec, const std::vector<nlohmann::json>& values);

// One evaluated point.
struct SearchEvaluation {
  long long index = 0;  // 0-based, in the method's order
  std::string phase;    // "global", "local" or "random"
  long long arm = 0;    // its combination of choice values
  std::vector<nlohmann::json> values;
  bool valid = true;  // false: its scenario is invalid or a trial failed
  std::string error;
  std::vector<double> scores;  // per replication r = 0…R-1
  double value = 0.0;          // the aggregate (NaN when not valid)
  long long best = 0;          // index of the best evaluation so far
};

struct SearchMethodResult {
  std::vector<SearchEvaluation> evaluations;
  long long best = -1;      // index into evaluations; -1: no valid one
  long long callbacks = 0;  // objective calls, cache hits included
  long long cache_hits = 0;
  double wall_seconds = 0.0;
  nlohmann::json phases = nlohmann::json::array();  // optimiser: what each phase did
};

struct SearchResult {
  SearchMethodResult optimizer;
  SearchMethodResult random;
  int threads = 1;
};

struct SearchRunOptions {
  int threads = 0;        // 0: OpenMP's default
  bool progress = false;  // a line per phase on stderr
};

// Runs both methods. Never throws for a trial's sake: an invalid point or a
// failed trial is an evaluation with valid = false.
SearchResult RunSearch(const SearchSpec& spec, const SearchRunOptions& options = {});

// True when a is better than b in the objective's sense (valid values).
bool SearchBetter(const SearchObjective& objective, double a, double b);

// The worst case of a search (the best evaluation of either method; the
// optimiser's on a tie) and the replication r whose score is the most
// extreme: what the ready scenario file and the trials line hold.
struct WorstCase {
  std::string method;  // "optimizer" or "random"
  const SearchEvaluation* evaluation = nullptr;
  int replication = 0;
};
WorstCase FindWorstCase(const SearchSpec& spec, const SearchResult& result);

// The trials line (usvdmpc.trial/2) of replication `trial` of a point's
// scenario document, as `usvdmpc run --replay` takes it: the search is
// written as a one-cell sweep of that document with the search's seed.
nlohmann::ordered_json SearchTrialLine(const SearchSpec& spec,
                                       const nlohmann::json& scenario_document,
                                       const TrialRecord& record);

// The files written beside the result.
struct SearchFiles {
  std::string result;    // --out
  std::string scenario;  // the worst case as a scenario file
  std::string trial;     // its trials line (run --replay FILE:1)
  std::string history;   // best score against evaluations (JSONL)
};
// RESULT.json -> RESULT.worst.json, RESULT.worst_trial.jsonl, RESULT.history.jsonl.
SearchFiles SearchFilesFor(const std::string& result_file);

// What the replay of the worst case gave (the CLI re-runs it to write the
// trials line).
struct WorstCaseReplay {
  TrialRecord record;
  double score = 0.0;
};

// usvdmpc.search/1 (see experiments/README.md).
nlohmann::json SearchResultJson(const SearchSpec& spec,
                                const SearchResult& result,
                                const SearchFiles& files,
                                const WorstCaseReplay& replay,
                                double wall_seconds);

// The history lines (one per evaluation, the optimiser's then the random
// search's) of the JSONL file.
std::vector<nlohmann::ordered_json> SearchHistoryLines(const SearchSpec& spec,
                                                       const SearchResult& result);

// A few lines for the terminal.
std::string SearchSummaryText(const nlohmann::json& result);

}  // namespace usvdmpc
