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
#include <vector>

#include <nlohmann/json.hpp>

namespace usvdmpc {

class TrialsJournal {
 public:
  // Opens `path` for appending; `truncate` empties it first (a fresh sweep),
  // otherwise (resume) the complete lines already there stay and a torn last
  // line is cut off (CutTornTail), so that no appended line is glued to it. Throws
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

// Truncates `path` after its last newline: the bytes of a line a crash left
// unfinished. Returns how many bytes were cut (0 for a missing or empty file,
// or one that ends with a newline); throws std::runtime_error when it cannot.
long long CutTornTail(const std::string& path);

// Reads the complete lines of a trials.jsonl file in file order, calling
// `on_line(text, number)` with each parseable JSON object (1-based line
// numbers); a torn last line (no newline, or not valid JSON at the end) is
// skipped, as after a crash. A missing file reads as empty. Returns how many
// complete lines were skipped because they are not JSON objects (damage
// from outside: the tool never writes such a line), for the caller to warn.
long long ReadTrialLines(const std::string& path,
                         const std::function<void(const nlohmann::json&, long long)>& on_line);

// Writes `out` atomically with the trial lines of `inputs` sorted by
// (cell, trial); lines that are not trial lines, and torn last lines, are
// dropped. With `refuse_overlap` a (cell, trial) found in two inputs, or two
// sweep hashes, is an InputError naming the file and line; otherwise the
// first line of a (cell, trial) is kept. Holds 32 bytes per line in memory
// (an index), not the lines. `out` may be one of the inputs. Returns how
// many complete lines were dropped as not trial lines.
long long WriteSortedTrials(const std::vector<std::string>& inputs,
                            const std::string& out,
                            bool refuse_overlap);

// WriteSortedTrials({path}, path, false): the end of a sweep.
long long SortTrialsFile(const std::string& path);

}  // namespace usvdmpc
