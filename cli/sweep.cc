// usvdmpc sweep: a seeded, parallel Monte Carlo sweep, with durable trial
// lines, resume, shards and an orderly stop on SIGINT/SIGTERM.
#include <csignal>
#include <cstdio>
#include <iostream>

#include "common.h"
#include "usvdmpc/base/errors.h"
#include "usvdmpc/base/files.h"
#include "usvdmpc/mc/resume.h"
#include "usvdmpc/mc/summary.h"
#include "usvdmpc/mc/sweep.h"
#include "usvdmpc/mpi/sweep_mpi.h"
#include "usvdmpc/mc/sweep_runner.h"
#include "mc/trials_file.h"

namespace usvdmpc::cli {

const char* const kSweepUsage =
    "usage: usvdmpc sweep SWEEP.json --out FILE [--trials-out FILE.jsonl] [--threads N]\n"
    "                     [--trials N] [--shard K/N] [--resume] [--mpi] [--no-progress]\n"
    "  Runs every cell of the sweep's grid `trials` times in parallel and writes the\n"
    "  usvdmpc.summary/2 document (--out - to standard output). --trials-out appends one\n"
    "  usvdmpc.trial/2 line per finished trial as it completes and sorts the file at the\n"
    "  end; --resume keeps the complete lines of that file (same sweep, checked by its\n"
    "  hash) and runs only the missing trials; --trials N overrides the file's count (it\n"
    "  may extend a resumed sweep); --shard K/N runs shard K (0-based) of N, to be joined\n"
    "  with `usvdmpc merge`. SIGINT or SIGTERM: no new trial starts, the running ones\n"
    "  finish, the summary is written with \"complete\": false, exit 130 or 143.\n"
    "  --mpi (under mpirun, when built with MPI): rank 0 hands out blocks of trials to the\n"
    "  other ranks and writes the outputs; the summary equals one process's.\n";

namespace {

// Trials a rank gets at a time under --mpi: enough to keep its threads busy
// between messages, few enough to balance the ranks at the end.
constexpr int kMpiBlock = 16;

std::atomic<bool> g_stop{false};
volatile std::sig_atomic_t g_signal = 0;

extern "C" void OnSignal(int signal) {
  g_signal = signal;
  g_stop.store(true);
}

// Installs OnSignal for SIGINT and SIGTERM for the life of the object.
class SignalGuard {
 public:
  SignalGuard() {
    struct sigaction action = {};
    action.sa_handler = OnSignal;
    sigemptyset(&action.sa_mask);
    sigaction(SIGINT, &action, &old_int_);
    sigaction(SIGTERM, &action, &old_term_);
  }
  ~SignalGuard() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }

 private:
  struct sigaction old_int_ = {}, old_term_ = {};
};

Shard ParseShard(const std::string& text) {
  const size_t slash = text.find('/');
  if (slash == std::string::npos) throw UsageError("--shard takes K/N, not '" + text + "'");
  Shard shard;
  try {
    const std::string k = text.substr(0, slash), n = text.substr(slash + 1);
    size_t used = 0;
    if (k.empty() || k[0] < '0' || k[0] > '9') throw std::invalid_argument(k);
    shard.index = std::stoll(k, &used);
    if (used != k.size()) throw std::invalid_argument(k);
    shard.count = PositiveFlag("--shard N", n);
  } catch (const UsageError&) {
    throw;
  } catch (const std::exception&) {
    throw UsageError("--shard takes K/N with 0 <= K < N, not '" + text + "'");
  }
  if (shard.index >= shard.count) {
    throw UsageError("--shard K/N needs 0 <= K < N, got " + text);
  }
  return shard;
}

}  // namespace

int Sweep(const std::vector<std::string>& args) {
  std::string sweep_file, out, trials_out;
  SweepRunOptions options;
  bool progress = true, resume = false, mpi = false;
  long long trials_override = 0;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (IsHelp(a)) {
      throw HelpRequested();
    } else if (a == "--out") {
      out = FlagValue(args, &i);
    } else if (a == "--trials-out") {
      trials_out = FlagValue(args, &i);
    } else if (a == "--threads") {
      options.threads = ThreadsFlag(FlagValue(args, &i));
    } else if (a == "--trials") {
      trials_override = PositiveFlag(a, FlagValue(args, &i));
    } else if (a == "--shard") {
      options.shard = ParseShard(FlagValue(args, &i));
    } else if (a == "--resume") {
      resume = true;
    } else if (a == "--mpi") {
      mpi = true;
    } else if (a == "--no-progress") {
      progress = false;
    } else if (!a.empty() && a[0] == '-') {
      throw UsageError("unknown option " + a);
    } else if (sweep_file.empty()) {
      sweep_file = a;
    } else {
      throw UsageError("unexpected argument " + a);
    }
  }
  if (sweep_file.empty()) throw UsageError("sweep needs a sweep file");
  if (out.empty()) throw UsageError("sweep needs --out FILE");
  if (trials_out == "-") throw UsageError("--trials-out needs a file name");
  if (resume && trials_out.empty()) {
    throw UsageError("--resume needs --trials-out: the trials file it resumes from");
  }
  if (mpi && !MpiBuilt()) {
    throw UsageError("--mpi: this usvdmpc was built without MPI (install libopenmpi-dev and "
                     "rebuild)");
  }
  std::unique_ptr<MpiSession> session;
  if (mpi) session = std::make_unique<MpiSession>();
  const bool root = !session || session->root();
  SweepSpec spec = LoadSweep(sweep_file);
  if (trials_override > 0) {
    if (trials_override > kMaxTrialsPerCell ||
        trials_override * CellCount(spec) > kMaxTotalTrials) {
      throw InputError("--trials", "",
                       std::to_string(trials_override) + " trials per cell x " +
                           std::to_string(CellCount(spec)) + " cells is above the caps (" +
                           std::to_string(kMaxTrialsPerCell) + " per cell, " +
                           std::to_string(kMaxTotalTrials) + " in all)");
    }
    spec.trials = static_cast<int>(trials_override);
    spec.as_given["trials"] = spec.trials;  // the summary echoes what ran
    if (spec.stop) spec.stop->every = std::min(spec.stop->every, spec.trials);
  }
  ValidateSweep(spec);
  // Outputs are checked now, not after an hour of trials; under MPI by rank
  // 0, and the other ranks leave with it.
  std::vector<std::string> inputs = {sweep_file};
  if (spec.base_source != spec.source) inputs.push_back(spec.base_source);
  if (session) {
    bool ok = true;
    if (root) {
      try {
        CheckOutputFiles({out, trials_out}, inputs);
      } catch (const InputError&) {
        session->Agree(false);
        throw;
      }
    }
    ok = session->Agree(ok);
    if (!ok) return kExitBadInput;
  } else {
    CheckOutputFiles({out, trials_out}, inputs);
  }

  std::vector<CellAccumulator> cells(static_cast<size_t>(CellCount(spec)));
  TrialSet done(TotalTrials(spec));
  SweepRunInfo info;
  info.shard = options.shard;
  info.ranks = session ? session->size() : 1;
  if (resume && root) {
    const ResumeResult resumed = ResumeFromTrials(trials_out, spec, options.shard, &done, &cells);
    if (resumed.skipped_lines > 0) {
      std::fprintf(stderr,
                   "usvdmpc: warning: %s: %lld complete line(s) are not JSON trial lines: "
                   "skipped (their trials, if any, run again)\n",
                   trials_out.c_str(), resumed.skipped_lines);
    }
    info.trials_resumed = resumed.resumed;
    options.done = &done;
  }
  std::unique_ptr<TrialsJournal> journal;
  const TrialLineWriter lines(spec);
  if (!trials_out.empty() && root) {
    journal = std::make_unique<TrialsJournal>(trials_out, /*truncate=*/!resume);
    options.on_trial = [&](const TrialRecord& record, const TrialTiming&) {
      journal->Append(lines.Line(record).dump());
    };
  }
  options.progress = root && progress;
  options.stop = &g_stop;
  SweepResult result;
  {
    const SignalGuard guard;
    result = session ? RunSweepMpi(*session, spec, options, std::move(cells), kMpiBlock)
                     : RunSweep(spec, options, std::move(cells));
    if (!root) return 0;
    // Signals from here on only set the flag: the outputs are written whole.
    info.threads = result.threads;
    info.trials_run = result.trials_run;
    info.wall_seconds = result.wall_seconds;
    info.complete = result.complete;
    if (journal) {
      journal->Close();
      SortTrialsFile(trials_out);
    }
    const nlohmann::json summary =
        SweepSummaryJson(spec, result.accumulators, result.stopped_by_rule, info);
    if (out == "-") {
      std::cout << summary.dump(1) << "\n";
    } else {
      WriteJsonAtomically(out, summary);
    }
    std::FILE* text = out == "-" ? stderr : stdout;
    std::fputs(SweepSummaryText(summary).c_str(), text);
    if (out != "-") std::fprintf(text, "  wrote %s\n", out.c_str());
    if (!trials_out.empty()) std::fprintf(text, "  wrote %s\n", trials_out.c_str());
  }
  if (g_signal != 0 && !result.complete) return 128 + g_signal;
  return 0;
}

}  // namespace usvdmpc::cli
