#include "usvdmpc/trials_file.h"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <tuple>
#include <vector>

#include "usvdmpc/scenario_io.h"

namespace usvdmpc {

using nlohmann::json;

TrialsJournal::TrialsJournal(const std::string& path, bool truncate) : path_(path) {
  file_ = std::fopen(path.c_str(), truncate ? "wb" : "ab");
  if (!file_) throw std::runtime_error("cannot open " + path + ": " + std::strerror(errno));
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

void ReadTrialLines(const std::string& path,
                    const std::function<void(const json&, long long)>& on_line) {
  ForEachCompleteLine(path, [&](const std::string& text, long long, long long number) {
    json line = ParseLine(text);
    if (line.is_discarded() || !line.is_object()) return;
    on_line(line, number);
  });
}

void WriteSortedTrials(const std::vector<std::string>& inputs,
                       const std::string& out,
                       bool refuse_overlap) {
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
}

void SortTrialsFile(const std::string& path) { WriteSortedTrials({path}, path, false); }

}  // namespace usvdmpc
