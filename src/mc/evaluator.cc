#include "usvdmpc/mc/evaluator.h"

#include <exception>
#include <utility>

#include "usvdmpc/io/scenario_io.h"

namespace usvdmpc {

std::string TrialErrorText(const InputError& error) {
  return error.json_path().empty() ? error.message() : error.json_path() + ": " + error.message();
}

TrialEvaluator::TrialEvaluator() = default;
TrialEvaluator::~TrialEvaluator() = default;

std::unique_ptr<TrialWorkspace> TrialEvaluator::Acquire() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (free_.empty()) return std::make_unique<TrialWorkspace>();
  std::unique_ptr<TrialWorkspace> workspace = std::move(free_.back());
  free_.pop_back();
  return workspace;
}

void TrialEvaluator::Release(std::unique_ptr<TrialWorkspace> workspace) {
  std::lock_guard<std::mutex> lock(mutex_);
  free_.push_back(std::move(workspace));
}

TrialRecord TrialEvaluator::Evaluate(const TrialPoint& point,
                                     const Scenario& scenario,
                                     TrialResult* result) {
  TrialRecord record;
  record.cell = point.cell;
  record.trial = point.trial;
  // Taken inside the try block, so that a failure to build a workspace is a
  // failed trial rather than an exception leaving a parallel region.
  std::unique_ptr<TrialWorkspace> workspace;
  try {
    workspace = Acquire();
    TrialOptions options;
    options.seed = point.seed;
    options.trial_index = static_cast<uint64_t>(point.trial);
    options.record_trace = false;
    TrialResult local;
    TrialResult& out = result ? *result : local;
    out = RunTrial(scenario, options, workspace.get());
    record.metrics = out.metrics;
    record.upper = TotalsOf(out.upper);
    record.lower = TotalsOf(out.lower);
    record.status = TrialStatus::kCompleted;
    Release(std::move(workspace));
  } catch (const std::exception& e) {
    // The workspace is dropped: its solvers may be in any state now.
    record.status = TrialStatus::kFailed;
    record.error = e.what();
  } catch (...) {
    record.status = TrialStatus::kFailed;
    record.error = "unknown exception";
  }
  return record;
}

TrialRecord TrialEvaluator::Evaluate(const TrialPoint& point,
                                     const std::function<Scenario()>& resolve,
                                     TrialResult* result) {
  TrialRecord record;
  record.cell = point.cell;
  record.trial = point.trial;
  Scenario scenario;
  try {
    scenario = resolve();
  } catch (const InputError& e) {
    record.status = TrialStatus::kInvalid;
    record.error = TrialErrorText(e);
    return record;
  } catch (const std::exception& e) {
    record.status = TrialStatus::kFailed;
    record.error = e.what();
    return record;
  } catch (...) {
    record.status = TrialStatus::kFailed;
    record.error = "unknown exception";
    return record;
  }
  return Evaluate(point, scenario, result);
}

TrialRecord TrialEvaluator::EvaluateSweepTrial(const SweepSpec& spec,
                                               long long cell,
                                               long long trial,
                                               TrialResult* result) {
  const TrialPoint point{cell, trial, spec.seed};
  return Evaluate(
      point,
      [&] {
        const TrialDocument doc = MakeTrialDocument(spec, cell, static_cast<uint64_t>(trial));
        return ScenarioFromJson(doc.scenario, spec.source);
      },
      result);
}

}  // namespace usvdmpc
