// A sweep over MPI ranks (`mpirun -np P usvdmpc sweep … --mpi`). Optional:
// built when CMake finds MPI (Debian's OpenMPI); without it every function
// here reports that MPI is not built in.
//
// Rank 0 hands out blocks of trials, in the order of a one-process run
// (sweep_scheduler.h), to the other ranks as they free up; each runs its
// block with OpenMP threads and sends back the cells' accumulator states
// (and the trial records when trials.jsonl is written), which rank 0 merges
// exactly. So the summary equals one process's, whatever the ranks, threads
// and timing. Rank 0 runs no trials itself: with P ranks, P − 1 compute.
#pragma once

#include <memory>
#include <vector>

#include "usvdmpc/mc/accumulator.h"
#include "usvdmpc/mc/sweep.h"
#include "usvdmpc/mc/sweep_runner.h"

namespace usvdmpc {

// True when the library was built with MPI.
bool MpiBuilt();

// MPI_Init on construction (threads funnelled through the main thread),
// MPI_Finalize on destruction. Throws std::runtime_error without MPI.
class MpiSession {
 public:
  MpiSession();
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool root() const { return rank_ == 0; }
  // Rank 0's `ok`, known to every rank (a broadcast): the ranks leave
  // together when rank 0 refuses its outputs.
  bool Agree(bool ok) const;

 private:
  int rank_ = 0, size_ = 1;
};

// Runs the sweep over the session's ranks (see above): on rank 0 the result
// with every cell's accumulator and options.on_trial called for each trial
// (with its record; solve times travel inside the states); on the other
// ranks an empty result. `block` trials go to a rank at a time (fewer at
// the end of a cell's stopping-rule block). With one rank, RunSweep.
SweepResult RunSweepMpi(const MpiSession& session,
                        const SweepSpec& spec,
                        const SweepRunOptions& options,
                        std::vector<CellAccumulator> initial,
                        int block);

}  // namespace usvdmpc
