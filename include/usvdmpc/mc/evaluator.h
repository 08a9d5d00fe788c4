// The one Monte Carlo evaluator: a trial point in, a trial record out. The
// sweep (sweep_runner.h), the MPI ranks (mpi/sweep_mpi.h) and the worst-case
// search (search/search.h) all run their trials through it, so a trial's
// outcome — completed, invalid scenario, or failed — is decided in one place.
//
// A point is what decides a trial (SPEC §12): its scenario, the master seed
// and the trial index k (the trial's random streams come from (seed, k)
// alone), plus the cell it is reported under. The evaluator owns the
// TrialWorkspaces the trials run on, one per trial running at a time; since
// a trial's result does not depend on the workspace's history, which thread
// or workspace runs a point changes no number.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "usvdmpc/mc/accumulator.h"
#include "usvdmpc/mc/sweep.h"
#include "usvdmpc/model/scenario.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc {

class InputError;  // io/scenario_io.h

// What decides one trial but its scenario.
struct TrialPoint {
  long long cell = 0;   // reported in the record (a sweep's cell; 0 for a search)
  long long trial = 0;  // the trial index k of TrialOptions
  uint64_t seed = 0;    // the master seed
};

class TrialEvaluator {
 public:
  TrialEvaluator();
  ~TrialEvaluator();
  TrialEvaluator(const TrialEvaluator&) = delete;
  TrialEvaluator& operator=(const TrialEvaluator&) = delete;

  // Runs `point` on `scenario`: a record with status kCompleted, or kFailed
  // with the exception's message when the trial threw. `result`, when given,
  // receives the whole TrialResult (solve records and step timing, for the
  // accumulator's times). Thread-safe; never throws for the trial's sake.
  TrialRecord Evaluate(const TrialPoint& point,
                       const Scenario& scenario,
                       TrialResult* result = nullptr);

  // The same with the scenario built by `resolve` first: an InputError it
  // throws makes the record kInvalid ("json.path: message"), any other
  // exception kFailed.
  TrialRecord Evaluate(const TrialPoint& point,
                       const std::function<Scenario()>& resolve,
                       TrialResult* result = nullptr);

  // Trial k of a sweep's cell: the scenario of MakeTrialDocument(spec, cell,
  // k) read as the sweep file's, with the sweep's seed.
  TrialRecord EvaluateSweepTrial(const SweepSpec& spec,
                                 long long cell,
                                 long long trial,
                                 TrialResult* result = nullptr);

 private:
  std::unique_ptr<TrialWorkspace> Acquire();
  void Release(std::unique_ptr<TrialWorkspace> workspace);

  // Free workspaces: a trial takes one (or makes one) and gives it back when
  // it completed. A pool rather than one per OpenMP thread number, because
  // the search runs trials from nested places (arms in parallel, or one
  // point's replications in parallel).
  std::mutex mutex_;
  std::vector<std::unique_ptr<TrialWorkspace>> free_;
};

// The error of a trial whose scenario is invalid, as its record and a search
// evaluation carry it: "json.path: message", or the message alone when the
// error has no path.
std::string TrialErrorText(const InputError& error);

}  // namespace usvdmpc
