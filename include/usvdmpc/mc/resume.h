// Resuming a sweep (SPEC §13, `usvdmpc sweep --resume`): the trials an
// earlier run of the same sweep wrote to its trials.jsonl are taken back —
// their records into the cells' accumulators, their flat indices into the
// set the runner skips — so that only the missing trials run and the
// summary equals an uninterrupted run's.
#pragma once

#include <string>
#include <vector>

#include "usvdmpc/mc/accumulator.h"
#include "usvdmpc/mc/sweep.h"
#include "usvdmpc/mc/sweep_runner.h"

namespace usvdmpc {

struct ResumeResult {
  long long resumed = 0;  // trials taken from the file
  // Complete lines that are not JSON objects (damage from outside: the tool
  // never writes one); their trials, if any, run again. The caller warns.
  long long skipped_lines = 0;
};

// Reads the trials file `file` (a missing file reads as empty; a torn last
// line is ignored) and adds each line's trial that `shard` owns, below
// spec.trials and not yet in `done`, to `cells` (one accumulator per cell)
// and `done`. Throws InputError naming FILE:LINE for a line of another
// schema (`schema`) or another sweep (`sweep_hash`: resume needs the same
// seed, scenario, grid and draws), or without a valid cell and trial.
ResumeResult ResumeFromTrials(const std::string& file,
                              const SweepSpec& spec,
                              const Shard& shard,
                              TrialSet* done,
                              std::vector<CellAccumulator>* cells);

}  // namespace usvdmpc
