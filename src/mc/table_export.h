// Flat tables for pandas and spreadsheets (`usvdmpc export`): a summary as one
// row per cell, trials.jsonl as one row per trial, with dotted column names
// (params.pv.sigma, success.rate, success.ci95_lo, metrics.faults[0].onset).
#pragma once

#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

namespace usvdmpc {

// A summary's cells as CSV: cell, params.*, detector, faults_per_trial and
// every statistic (not the mergeable state).
void WriteSummaryCsv(const nlohmann::json& summary, std::ostream& out);

// A trials.jsonl file as CSV: cell, trial, seed, status, error, params.*,
// draws.*, metrics.* and solver.* (not the scenario). Reads the file twice
// (once for the columns), holding one line at a time. Returns how many
// complete lines were skipped as not JSON objects.
long long WriteTrialsCsv(const std::string& trials_file, std::ostream& out);

}  // namespace usvdmpc
