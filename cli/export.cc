// usvdmpc export: a summary or a trials.jsonl file as a flat CSV table that
// pandas.read_csv reads as it is.
#include <cstdio>
#include <iostream>

#include "common.h"
#include "usvdmpc/base/errors.h"
#include "usvdmpc/base/files.h"
#include "usvdmpc/base/json.h"
#include "mc/table_export.h"
#include "mc/trials_file.h"

namespace usvdmpc::cli {

const char* const kExportUsage =
    "usage: usvdmpc export SUMMARY.json|TRIALS.jsonl --csv FILE\n"
    "  A summary becomes one row per cell (cell, params.*, detector, success.rate,\n"
    "  success.ci95_lo, detection.late.rate, ...), a trials file one row per trial (cell,\n"
    "  trial, seed, status, params.*, draws.*, metrics.*, solver.*). --csv - writes to\n"
    "  standard output.\n";

int Export(const std::vector<std::string>& args) {
  std::string input, csv;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (IsHelp(a)) throw HelpRequested();
    if (a == "--csv") {
      csv = FlagValue(args, &i);
    } else if (!a.empty() && a[0] == '-') {
      throw UsageError("unknown option " + a);
    } else if (input.empty()) {
      input = a;
    } else {
      throw UsageError("unexpected argument " + a);
    }
  }
  if (input.empty()) throw UsageError("export needs a summary or trials file");
  if (csv.empty()) throw UsageError("export needs --csv FILE");
  CheckOutputFiles({csv}, {input});
  bool trials = false;
  ReadTrialLines(input, [&](const nlohmann::json& line, long long number) {
    if (number == 1 && line.value("schema", "") == "usvdmpc.trial/2") trials = true;
  });
  nlohmann::json summary;
  if (!trials) {
    summary = ReadJsonFile(input);
    if (!summary.is_object() || summary.value("schema", "") != "usvdmpc.summary/2" ||
        !summary.contains("cells") || !summary["cells"].is_array()) {
      throw InputError(input, "schema", "neither a usvdmpc.summary/2 document nor trials.jsonl");
    }
  }
  long long skipped = 0;
  const auto write = [&](std::ostream& out) {
    if (trials) {
      skipped = WriteTrialsCsv(input, out);
    } else {
      WriteSummaryCsv(summary, out);
    }
  };
  if (csv == "-") {
    write(std::cout);
  } else {
    WriteFileAtomically(csv, write);
    std::printf("wrote %s\n", csv.c_str());
  }
  if (skipped > 0) {
    std::fprintf(stderr, "usvdmpc: warning: %s: %lld complete line(s) are not JSON trial lines: "
                         "left out of the table\n", input.c_str(), skipped);
  }
  return 0;
}

}  // namespace usvdmpc::cli
