// usvdmpc merge: joins the summaries (or trials.jsonl files) of a sweep's
// shards into the summary (or trials file) of the whole sweep.
#include <cstdio>
#include <iostream>

#include "common.h"
#include "usvdmpc/base/files.h"
#include "usvdmpc/base/json.h"
#include "usvdmpc/mc/summary.h"
#include "mc/trials_file.h"

namespace usvdmpc::cli {

const char* const kMergeUsage =
    "usage: usvdmpc merge SUMMARY.json... --out FILE\n"
    "       usvdmpc merge TRIALS.jsonl... --out FILE.jsonl\n"
    "  Joins the outputs of `usvdmpc sweep --shard K/N` runs of one sweep. Summaries: the\n"
    "  cells' states are merged exactly and every statistic and ROC curve recomputed, so\n"
    "  the result equals the unsharded summary (meta and solve times aside). Trials files:\n"
    "  every line, in (cell, trial) order. Summaries of different sweeps, or shards that\n"
    "  overlap, are refused (exit 2).\n";

int Merge(const std::vector<std::string>& args) {
  std::vector<std::string> inputs;
  std::string out;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (IsHelp(a)) throw HelpRequested();
    if (a == "--out") {
      out = FlagValue(args, &i);
    } else if (!a.empty() && a[0] == '-') {
      throw UsageError("unknown option " + a);
    } else {
      inputs.push_back(a);
    }
  }
  if (inputs.empty()) throw UsageError("merge needs the files to merge");
  if (out.empty()) throw UsageError("merge needs --out FILE");
  CheckOutputFiles({out}, inputs);
  // Trials files are told apart by their first line (a trial line).
  bool trials = false;
  ReadTrialLines(inputs[0], [&](const nlohmann::json& line, long long number) {
    if (number == 1 && line.value("schema", "") == "usvdmpc.trial/2") trials = true;
  });
  if (trials) {
    if (out == "-") throw UsageError("merging trials files needs --out FILE");
    const long long dropped = WriteSortedTrials(inputs, out, /*refuse_overlap=*/true);
    if (dropped > 0) {
      std::fprintf(stderr, "usvdmpc: warning: %lld complete line(s) of the inputs are not trial "
                           "lines: left out of %s\n", dropped, out.c_str());
    }
    std::printf("merged %zu trials files into %s\n", inputs.size(), out.c_str());
    return 0;
  }
  std::vector<nlohmann::json> summaries;
  for (const std::string& input : inputs) summaries.push_back(ReadJsonFile(input));
  const nlohmann::json merged = MergeSummaries(summaries, inputs);
  if (out == "-") {
    std::cout << merged.dump(1) << "\n";
  } else {
    WriteJsonAtomically(out, merged);
  }
  std::FILE* text = out == "-" ? stderr : stdout;
  std::fputs(SweepSummaryText(merged).c_str(), text);
  if (out != "-") std::fprintf(text, "  wrote %s\n", out.c_str());
  return 0;
}

}  // namespace usvdmpc::cli
