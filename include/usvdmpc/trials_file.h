// trials.jsonl, the one append-only output (SPEC §13): a usvdmpc.trial/2 line
// per finished trial, appended and flushed as the trial completes (completion
// order, so nothing finished is held back in memory and a crash loses only
// the trials in flight), then rewritten atomically in (cell, trial) order at
// the end of the sweep, so a finished sweep's file is deterministic.
#pragma once

#include <cstdio>
#include <functional>
#include <mutex>
#include <string>

#include <nlohmann/json.hpp>

namespace usvdmpc {

class TrialsJournal {
 public:
  // Opens `path` for appending; `truncate` empties it first (a fresh sweep),
  // otherwise (resume) the lines already there stay. Throws
  // std::runtime_error when the file cannot be opened.
  TrialsJournal(const std::string& path, bool truncate);
  ~TrialsJournal();
  TrialsJournal(const TrialsJournal&) = delete;
  TrialsJournal& operator=(const TrialsJournal&) = delete;

  // Appends one line and flushes it to the kernel; thread-safe. Throws
  // std::runtime_error on a write error (a full disk).
  void Append(const std::string& line);
  void Close();

 private:
  std::mutex mutex_;
  std::FILE* file_ = nullptr;
  std::string path_;
};

// Reads the complete lines of a trials.jsonl file in file order, calling
// `on_line(text, number)` with each parseable JSON object (1-based line
// numbers); a torn last line (no newline, or not valid JSON at the end) is
// skipped, as after a crash. A missing file reads as empty.
void ReadTrialLines(const std::string& path,
                    const std::function<void(const nlohmann::json&, long long)>& on_line);

// Rewrites `path` atomically with its lines sorted by (cell, trial), keeping
// for each flat index cell·trials_per_cell + trial only its first complete
// line; lines that are not trial lines are dropped. Holds 16 bytes per line
// in memory (an index), not the lines.
void SortTrialsFile(const std::string& path, long long trials_per_cell);

}  // namespace usvdmpc
