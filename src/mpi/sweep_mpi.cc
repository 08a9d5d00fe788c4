#include "usvdmpc/mpi/sweep_mpi.h"

#include <stdexcept>

#ifdef USVDMPC_HAVE_MPI

#include <mpi.h>
#include <omp.h>

#include <chrono>
#include <deque>
#include <map>
#include <mutex>
#include <string>

#include "mc/sweep_scheduler.h"
#include "mc/progress.h"
#include "usvdmpc/mc/evaluator.h"
#include "usvdmpc/mc/summary.h"

namespace usvdmpc {

using nlohmann::json;

namespace {

constexpr int kTagResults = 1;  // worker -> rank 0: what the last block gave
constexpr int kTagWork = 2;     // rank 0 -> worker: the next block (empty: done)

void SendJson(const json& message, int to, int tag) {
  const std::string text = message.dump();
  MPI_Send(text.data(), static_cast<int>(text.size()), MPI_CHAR, to, tag, MPI_COMM_WORLD);
}

json ReceiveJson(int from, int tag, int* source) {
  MPI_Status status;
  MPI_Probe(from, tag, MPI_COMM_WORLD, &status);
  int size = 0;
  MPI_Get_count(&status, MPI_CHAR, &size);
  std::string text(static_cast<size_t>(size), '\0');
  MPI_Recv(text.data(), size, MPI_CHAR, status.MPI_SOURCE, tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  if (source) *source = status.MPI_SOURCE;
  return json::parse(text);
}

// A worker's block: its trials with OpenMP threads (the one evaluator, as
// a one-process sweep runs them), the touched cells'
// accumulators and, when asked, the trial records.
json RunBlock(const SweepSpec& spec,
              const std::vector<long long>& indices,
              const SweepRunOptions& options,
              bool want_records) {
  std::map<long long, CellAccumulator> cells;
  std::mutex mutex;
  std::vector<json> records(indices.size());
  std::vector<char> ran(indices.size(), 0);
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  const long long n = static_cast<long long>(indices.size());
  TrialEvaluator evaluator;
#pragma omp parallel num_threads(threads)
  {
    TrialResult result;
#pragma omp for schedule(dynamic, 1)
    for (long long i = 0; i < n; ++i) {
      if (options.stop && options.stop->load()) continue;
      const long long index = indices[static_cast<size_t>(i)];
      const long long cell = index / spec.trials;
      const TrialRecord record =
          evaluator.EvaluateSweepTrial(spec, cell, index % spec.trials, &result);
      TrialTiming timing;
      if (record.status == TrialStatus::kCompleted) {
        timing = {&result.upper, &result.lower, &result.timing};
      }
      {
        std::lock_guard<std::mutex> lock(mutex);
        CellAccumulator& acc = cells[cell];
        acc.Add(record);
        acc.AddTiming(timing);
      }
      if (want_records) {
        json r = json(TrialRecordJson(record));
        r["cell"] = record.cell;
        r["trial"] = record.trial;
        records[static_cast<size_t>(i)] = std::move(r);
      }
      ran[static_cast<size_t>(i)] = 1;
    }
  }
  json out = {{"indices", json::array()}, {"states", json::array()}, {"records", json::array()}};
  for (size_t i = 0; i < indices.size(); ++i) {
    if (!ran[i]) continue;
    out["indices"].push_back(indices[i]);
    if (want_records) out["records"].push_back(std::move(records[i]));
  }
  for (const auto& [cell, acc] : cells) out["states"].push_back({cell, acc.State()});
  return out;
}

void Worker(const SweepSpec& spec, const SweepRunOptions& options, bool want_records) {
  json results = {{"indices", json::array()}, {"states", json::array()}, {"records", json::array()}};
  for (;;) {
    SendJson(results, 0, kTagResults);
    const json work = ReceiveJson(0, kTagWork, nullptr);
    const std::vector<long long> indices = work.at("indices").get<std::vector<long long>>();
    if (indices.empty()) return;
    results = RunBlock(spec, indices, options, want_records);
  }
}

}  // namespace

bool MpiBuilt() { return true; }

MpiSession::MpiSession() {
  int initialized = 0;
  MPI_Initialized(&initialized);
  if (!initialized) {
    int provided = 0;
    MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  }
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

MpiSession::~MpiSession() {
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized) MPI_Finalize();
}

bool MpiSession::Agree(bool ok) const {
  int flag = ok ? 1 : 0;
  MPI_Bcast(&flag, 1, MPI_INT, 0, MPI_COMM_WORLD);
  return flag != 0;
}

SweepResult RunSweepMpi(const MpiSession& session,
                        const SweepSpec& spec,
                        const SweepRunOptions& options,
                        std::vector<CellAccumulator> initial,
                        int block) {
  if (session.size() == 1) return RunSweep(spec, options, std::move(initial));
  // Every rank learns whether rank 0 wants the records (trials.jsonl).
  const bool want_records = session.Agree(static_cast<bool>(options.on_trial));
  if (!session.root()) {
    Worker(spec, options, want_records);
    return SweepResult();
  }
  SweepResult result;
  result.cells = CellCount(spec);
  result.trials_per_cell = spec.trials;
  if (initial.empty()) initial.resize(static_cast<size_t>(result.cells));
  result.accumulators = std::move(initial);
  result.stopped_by_rule.assign(static_cast<size_t>(result.cells), false);
  std::vector<std::mutex> stripes(1);  // one thread here: the scheduler's rule checks only
  internal::Scheduler scheduler(spec, options, &result.accumulators, &stripes,
                                &result.stopped_by_rule);
  ProgressReporter progress(scheduler.Planned(),
                            ProgressReporter::ModeFor(options.progress, stderr));
  std::deque<int> parked;  // ranks waiting for a block a stopping rule may open
  int active = session.size() - 1;
  const auto start = std::chrono::steady_clock::now();
  // Gives `rank` its next block: true when it got one or was told to leave.
  const auto serve = [&](int rank) {
    std::vector<long long> indices;
    long long index = 0;
    internal::Scheduler::Take take = internal::Scheduler::Take::kGot;
    while (static_cast<int>(indices.size()) < block &&
           (take = scheduler.TryNext(&index)) == internal::Scheduler::Take::kGot) {
      indices.push_back(index);
    }
    if (indices.empty() && take == internal::Scheduler::Take::kWait) return false;
    SendJson({{"indices", indices}}, rank, kTagWork);
    if (indices.empty()) --active;
    return true;
  };
  while (active > 0) {
    int source = 0;
    const json results = ReceiveJson(MPI_ANY_SOURCE, kTagResults, &source);
    for (const json& entry : results.at("states")) {
      const long long cell = entry.at(0).get<long long>();
      result.accumulators.at(static_cast<size_t>(cell))
          .Merge(CellAccumulator::FromState(entry.at(1), "rank " + std::to_string(source), "state"));
    }
    if (options.on_trial) {
      for (const json& r : results.at("records")) {
        options.on_trial(TrialRecordFromJson(r, "rank " + std::to_string(source)), TrialTiming());
      }
    }
    for (const json& i : results.at("indices")) {
      scheduler.Finished(i.get<long long>());
      ++result.trials_run;
      progress.Done();
    }
    if (!serve(source)) parked.push_back(source);
    for (size_t k = parked.size(); k-- > 0;) {
      const int rank = parked.front();
      parked.pop_front();
      if (!serve(rank)) parked.push_back(rank);
    }
  }
  result.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  progress.Finish();
  result.threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  result.complete = scheduler.Exhausted();
  return result;
}

}  // namespace usvdmpc

#else  // !USVDMPC_HAVE_MPI

namespace usvdmpc {

namespace {
[[noreturn]] void NoMpi() {
  throw std::runtime_error("this usvdmpc was built without MPI (install libopenmpi-dev and "
                           "reconfigure)");
}
}  // namespace

bool MpiBuilt() { return false; }
MpiSession::MpiSession() { NoMpi(); }
MpiSession::~MpiSession() = default;
bool MpiSession::Agree(bool) const { NoMpi(); }
SweepResult RunSweepMpi(const MpiSession&,
                        const SweepSpec&,
                        const SweepRunOptions&,
                        std::vector<CellAccumulator>,
                        int) {
  NoMpi();
}

}  // namespace usvdmpc

#endif
