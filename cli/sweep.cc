// usvdmpc sweep: a seeded, parallel Monte Carlo sweep, with durable trial
// lines, resume, shards and an orderly stop on SIGINT/SIGTERM.
#include <csignal>
#include <cstdio>
#include <iostream>

#include "common.h"
#include "usvdmpc/scenario_io.h"
#include "usvdmpc/summary.h"
#include "usvdmpc/sweep.h"
#include "usvdmpc/sweep_runner.h"
#include "usvdmpc/trials_file.h"

namespace usvdmpc::cli {

const char* const kSweepUsage =
    "usage: usvdmpc sweep SWEEP.json --out FILE [--trials-out FILE.jsonl] [--threads N]\n"
    "                     [--trials N] [--shard K/N] [--resume] [--no-progress]\n"
    "  Runs every cell of the sweep's grid `trials` times in parallel and writes the\n"
    "  usvdmpc.summary/2 document (--out - to standard output). --trials-out appends one\n"
    "  usvdmpc.trial/2 line per finished trial as it completes and sorts the file at the\n"
    "  end; --resume keeps the complete lines of that file (same sweep, checked by its\n"
    "  hash) and runs only the missing trials; --trials N overrides the file's count (it\n"
    "  may extend a resumed sweep); --shard K/N runs shard K (0-based) of N, to be joined\n"
    "  with `usvdmpc merge`. SIGINT or SIGTERM: no new trial starts, the running ones\n"
    "  finish, the summary is written with \"complete\": false, exit 130 or 143.\n";

namespace {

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

TrialRecord RecordFromLine(const nlohmann::json& line, const std::string& source) {
  TrialRecord r;
  r.cell = line["cell"].get<long long>();
  r.trial = line["trial"].get<long long>();
  const std::string status = line.value("status", "");
  if (status == "completed") {
    r.status = TrialStatus::kCompleted;
    r.metrics = TrialMetricsFromJson(line["metrics"], source);
    for (auto [totals, name] : {std::pair{&r.upper, "upper"}, std::pair{&r.lower, "lower"}}) {
      const nlohmann::json& s = line.at("solver").at(name);
      totals->solves = s.at("solves").get<long long>();
      totals->iterations = s.at("iterations").get<long long>();
      totals->failures = s.at("failures").get<long long>();
      totals->not_converged = s.at("not_converged").get<long long>();
    }
  } else if (status == "invalid" || status == "failed") {
    r.status = status == "invalid" ? TrialStatus::kInvalid : TrialStatus::kFailed;
    r.error = line.value("error", "");
  } else {
    throw InputError(source, "status", "unknown trial status \"" + status + "\"");
  }
  return r;
}

// Reads the trials a previous run of this sweep finished into `done` and
// the cells' accumulators; refuses lines of another sweep.
long long ResumeFrom(const std::string& file,
                     const SweepSpec& spec,
                     const Shard& shard,
                     TrialSet* done,
                     std::vector<CellAccumulator>* cells) {
  const std::string hash = SweepHash(spec);
  const long long n_cells = CellCount(spec);
  long long resumed = 0;
  ReadTrialLines(file, [&](const nlohmann::json& line, long long number) {
    const std::string source = file + ":" + std::to_string(number);
    if (line.value("schema", "") != kTrialSchema) {
      throw InputError(source, "schema",
                       "not a " + std::string(kTrialSchema) + " line: cannot resume from it");
    }
    if (line.value("sweep_hash", "") != hash) {
      throw InputError(source, "sweep_hash",
                       "the line belongs to another sweep (hash " + line.value("sweep_hash", "?") +
                           ", this sweep " + hash +
                           "): resume needs the same seed, scenario, grid and draws");
    }
    if (!line.contains("cell") || !line["cell"].is_number_integer() || !line.contains("trial") ||
        !line["trial"].is_number_integer()) {
      throw InputError(source, "cell", "a trial line needs integer cell and trial");
    }
    const long long cell = line["cell"].get<long long>(), trial = line["trial"].get<long long>();
    if (cell < 0 || cell >= n_cells || trial < 0) {
      throw InputError(source, "cell", "no such cell or trial in this sweep");
    }
    if (trial >= spec.trials) return;  // beyond a smaller --trials: not part of this run
    const long long flat = cell * spec.trials + trial;
    if (!shard.Owns(spec, flat) || done->Contains(flat)) return;
    TrialRecord record;
    try {
      record = RecordFromLine(line, source);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(source, "", std::string("malformed trial line: ") + e.what());
    }
    (*cells)[static_cast<size_t>(cell)].Add(record);
    done->Insert(flat);
    ++resumed;
  });
  return resumed;
}

}  // namespace

int Sweep(const std::vector<std::string>& args) {
  std::string sweep_file, out, trials_out;
  SweepRunOptions options;
  bool progress = true, resume = false;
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
      const long long threads = PositiveFlag(a, FlagValue(args, &i));
      if (threads > 1024) throw UsageError("--threads is at most 1024");
      options.threads = static_cast<int>(threads);
    } else if (a == "--trials") {
      trials_override = PositiveFlag(a, FlagValue(args, &i));
    } else if (a == "--shard") {
      options.shard = ParseShard(FlagValue(args, &i));
    } else if (a == "--resume") {
      resume = true;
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
  SweepSpec spec = LoadSweep(sweep_file);
  if (trials_override > 0) {
    if (trials_override > std::numeric_limits<int>::max()) {
      throw InputError("--trials", "", "at most 10000000 trials per cell");
    }
    spec.trials = static_cast<int>(trials_override);
    spec.as_given["trials"] = spec.trials;  // the summary echoes what ran
    if (spec.stop) spec.stop->every = std::min(spec.stop->every, spec.trials);
  }
  ValidateSweep(spec);
  // Outputs are checked now, not after an hour of trials.
  std::vector<std::string> inputs = {sweep_file};
  if (spec.base_source != spec.source) inputs.push_back(spec.base_source);
  CheckOutputFiles({out, trials_out}, inputs);

  std::vector<CellAccumulator> cells(static_cast<size_t>(CellCount(spec)));
  TrialSet done(TotalTrials(spec));
  SweepRunInfo info;
  info.shard = options.shard;
  if (resume) {
    info.trials_resumed = ResumeFrom(trials_out, spec, options.shard, &done, &cells);
    options.done = &done;
  }
  std::unique_ptr<TrialsJournal> journal;
  if (!trials_out.empty()) {
    journal = std::make_unique<TrialsJournal>(trials_out, /*truncate=*/!resume);
    options.on_trial = [&](const TrialRecord& record, const TrialTiming&) {
      journal->Append(TrialLineJson(spec, record).dump());
    };
  }
  options.progress = ProgressReporter::ModeFor(progress, stderr);
  options.stop = &g_stop;
  SweepResult result;
  {
    const SignalGuard guard;
    result = RunSweep(spec, options, std::move(cells));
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
