#include "mc/trials_file.h"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <tuple>
#include <vector>

#include <unistd.h>

#include "usvdmpc/base/errors.h"
#include "usvdmpc/base/files.h"
#include "usvdmpc/base/json.h"

namespace usvdmpc {

using nlohmann::json;

TrialsJournal::TrialsJournal(const std::string& path, bool truncate) : path_(path) {
  if (!truncate) CutTornTail(path);
  file_ = std::fopen(path.c_str(), truncate ? "wb" : "ab");
  if (!file_) throw std::runtime_error("cannot open " + path + ": " + std::strerror(errno));
}

long long CutTornTail(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return 0;  // a missing file has no tail
  // Walk back from the end to the last newline, a block at a time.
  long long size = -1, keep = 0;
  if (std::fseek(f, 0, SEEK_END) == 0) size = std::ftell(f);
  char block[4096];
  for (long long end = size; end > 0 && keep == 0;) {
    const long long start = std::max(0LL, end - static_cast<long long>(sizeof block));
    if (std::fseek(f, static_cast<long>(start), SEEK_SET) != 0) break;
    const size_t n = static_cast<size_t>(end - start);
    if (std::fread(block, 1, n, f) != n) break;
    for (size_t i = n; i-- > 0;) {
      if (block[i] == '\n') {
        keep = start + static_cast<long long>(i) + 1;
        break;
      }
    }
    end = start;
  }
  std::fclose(f);
  if (size <= 0 || keep == size) return 0;
  // The bytes after the last newline are the torn line a crash left: without
  // the cut, the next appended line would be glued to them and lost.
  if (::truncate(path.c_str(), static_cast<off_t>(keep)) != 0) {
    throw std::runtime_error("cannot cut the torn last line of " + path + ": " +
                             std::strerror(errno));
  }
  return size - keep;
}

TrialsJournal::~TrialsJournal() {
  if (file_) std::fclose(file_);
}

void TrialsJournal::Append(const std::string& line) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!file_) throw std::runtime_error("cannot write " + path_ + ": closed");
  const bool ok = std::fwrite(line.data(), 1, line.size(), file_) == line.size() &&
                  std::fputc('\n', file_) != EOF && std::fflush(file_) == 0;
  if (!ok) throw std::runtime_error("cannot write " + path_ + ": " + std::strerror(errno));
}

void TrialsJournal::Close() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (file_ && std::fclose(file_) != 0) {
    file_ = nullptr;
    throw std::runtime_error("cannot write " + path_ + ": " + std::strerror(errno));
  }
  file_ = nullptr;
}

namespace {

// Calls on_line(text, offset, number) for every newline-terminated line.
void ForEachCompleteLine(
    const std::string& path,
    const std::function<void(const std::string&, long long, long long)>& on_line) {
  std::ifstream in(path, std::ios::binary);
  if (!in.is_open()) return;
  std::string text;
  long long offset = 0, number = 0;
  while (std::getline(in, text)) {
    ++number;
    const long long start = offset;
    offset += static_cast<long long>(text.size()) + 1;
    if (in.eof()) break;  // no newline: the torn last line of a crash
    on_line(text, start, number);
  }
}

// A line parsed as JSON, or discarded when it is not valid JSON (a number
// out of range, nesting deeper than kMaxJsonDepth included).
json ParseLine(const std::string& text) {
  try {
    return ParseJsonText(text, "");
  } catch (const InputError&) {
    return json(json::value_t::discarded);
  }
}

}  // namespace

long long ReadTrialLines(const std::string& path,
                         const std::function<void(const json&, long long)>& on_line) {
  long long skipped = 0;
  ForEachCompleteLine(path, [&](const std::string& text, long long, long long number) {
    json line = ParseLine(text);
    if (line.is_discarded() || !line.is_object()) {
      ++skipped;
      return;
    }
    on_line(line, number);
  });
  return skipped;
}

long long WriteSortedTrials(const std::vector<std::string>& inputs,
                            const std::string& out,
                            bool refuse_overlap) {
  long long dropped = 0;
  struct Entry {
    long long cell, trial;
    size_t file;
    long long offset, length;
  };
  std::vector<Entry> index;
  std::string hash;
  std::string hash_source;
  for (size_t f = 0; f < inputs.size(); ++f) {
    ForEachCompleteLine(inputs[f], [&](const std::string& text, long long offset, long long number) {
      const json line = ParseLine(text);
      if (line.is_discarded() || !line.is_object() || !line.contains("cell") ||
          !line.contains("trial") || !line["cell"].is_number_integer() ||
          !line["trial"].is_number_integer()) {
        ++dropped;
        return;  // not a trial line: dropped
      }
      const std::string source = inputs[f] + ":" + std::to_string(number);
      if (refuse_overlap) {
        const std::string h = line.value("sweep_hash", "");
        if (hash_source.empty()) {
          hash = h;
          hash_source = source;
        } else if (h != hash) {
          throw InputError(source, "sweep_hash",
                           "belongs to another sweep than " + hash_source + " (hash " + h +
                               " vs " + hash + ")");
        }
      }
      index.push_back({line["cell"].get<long long>(), line["trial"].get<long long>(), f, offset,
                       static_cast<long long>(text.size())});
    });
  }
  std::stable_sort(index.begin(), index.end(), [](const Entry& a, const Entry& b) {
    return a.cell != b.cell ? a.cell < b.cell : a.trial < b.trial;
  });
  std::vector<Entry> kept;
  kept.reserve(index.size());
  for (const Entry& e : index) {
    if (!kept.empty() && kept.back().cell == e.cell && kept.back().trial == e.trial) {
      if (refuse_overlap && kept.back().file != e.file) {
        throw InputError(inputs[e.file], "",
                         "cell " + std::to_string(e.cell) + " trial " + std::to_string(e.trial) +
                             " is also in " + inputs[kept.back().file] + ": the shards overlap");
      }
      continue;
    }
    kept.push_back(e);
  }
  std::vector<std::ifstream> files;
  for (const std::string& input : inputs) {
    files.emplace_back(input, std::ios::binary);
    if (!files.back().is_open()) throw std::runtime_error("cannot read " + input);
  }
  WriteFileAtomically(out, [&](std::ostream& stream) {
    std::string buffer;
    for (const Entry& e : kept) {
      std::ifstream& in = files[e.file];
      buffer.resize(static_cast<size_t>(e.length));
      in.seekg(e.offset);
      in.read(buffer.data(), e.length);
      if (!in) throw std::runtime_error("cannot read " + inputs[e.file]);
      stream.write(buffer.data(), e.length);
      stream.put('\n');
    }
  });
  return dropped;
}

long long SortTrialsFile(const std::string& path) { return WriteSortedTrials({path}, path, false); }

}  // namespace usvdmpc
