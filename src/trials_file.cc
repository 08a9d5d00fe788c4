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

}  // namespace

void ReadTrialLines(const std::string& path,
                    const std::function<void(const json&, long long)>& on_line) {
  ForEachCompleteLine(path, [&](const std::string& text, long long, long long number) {
    json line = json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (line.is_discarded() || !line.is_object()) return;
    on_line(line, number);
  });
}

void SortTrialsFile(const std::string& path, long long trials_per_cell) {
  struct Entry {
    long long flat, offset, length;
  };
  std::vector<Entry> index;
  ForEachCompleteLine(path, [&](const std::string& text, long long offset, long long) {
    const json line = json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (line.is_discarded() || !line.is_object() || !line.contains("cell") ||
        !line.contains("trial") || !line["cell"].is_number_integer() ||
        !line["trial"].is_number_integer()) {
      return;  // not a trial line: dropped
    }
    const long long flat =
        line["cell"].get<long long>() * trials_per_cell + line["trial"].get<long long>();
    index.push_back({flat, offset, static_cast<long long>(text.size())});
  });
  std::stable_sort(index.begin(), index.end(),
                   [](const Entry& a, const Entry& b) { return a.flat < b.flat; });
  index.erase(std::unique(index.begin(), index.end(),
                          [](const Entry& a, const Entry& b) { return a.flat == b.flat; }),
              index.end());
  std::ifstream in(path, std::ios::binary);
  if (!in.is_open()) throw std::runtime_error("cannot read " + path);
  WriteFileAtomically(path, [&](std::ostream& out) {
    std::string buffer;
    for (const Entry& e : index) {
      buffer.resize(static_cast<size_t>(e.length));
      in.seekg(e.offset);
      in.read(buffer.data(), e.length);
      if (!in) throw std::runtime_error("cannot read " + path);
      out.write(buffer.data(), e.length);
      out.put('\n');
    }
  });
}

}  // namespace usvdmpc
