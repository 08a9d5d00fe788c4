#include "usvdmpc/mc/resume.h"

#include "mc/trials_file.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/mc/summary.h"

namespace usvdmpc {

ResumeResult ResumeFromTrials(const std::string& file,
                              const SweepSpec& spec,
                              const Shard& shard,
                              TrialSet* done,
                              std::vector<CellAccumulator>* cells) {
  const std::string hash = SweepHash(spec);
  const long long n_cells = CellCount(spec);
  ResumeResult result;
  result.skipped_lines = ReadTrialLines(file, [&](const nlohmann::json& line, long long number) {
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
    const TrialRecord record = TrialRecordFromJson(line, source);
    (*cells)[static_cast<size_t>(cell)].Add(record);
    done->Insert(flat);
    ++result.resumed;
  });
  return result;
}

}  // namespace usvdmpc
