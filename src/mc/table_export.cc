#include "mc/table_export.h"

#include <algorithm>
#include <map>
#include <vector>

#include "mc/cell_description.h"
#include "mc/trials_file.h"

namespace usvdmpc {

using nlohmann::json;

namespace {

// Column name -> value, in first-appearance order.
using Row = std::vector<std::pair<std::string, json>>;

// Objects become dotted names; a [lo, hi] pair under a key ending in ci95
// becomes _lo/_hi; lists of objects (faults) are indexed; other lists stay
// one JSON-text cell.
void Flatten(const json& v, const std::string& name, Row* row) {
  if (v.is_object()) {
    for (const auto& item : v.items()) {
      Flatten(item.value(), name.empty() ? item.key() : name + "." + item.key(), row);
    }
  } else if (v.is_array() && name.size() >= 4 && name.compare(name.size() - 4, 4, "ci95") == 0 &&
             v.size() == 2) {
    row->emplace_back(name + "_lo", v[0]);
    row->emplace_back(name + "_hi", v[1]);
  } else if (v.is_array() && !v.empty() &&
             std::all_of(v.begin(), v.end(), [](const json& x) { return x.is_object(); }) &&
             name.find("excursions") == std::string::npos) {
    for (size_t i = 0; i < v.size(); ++i) Flatten(v[i], name + "[" + std::to_string(i) + "]", row);
  } else {
    row->emplace_back(name, v);
  }
}

// RFC 4180: quoted when it has a comma, a quote or a line break.
std::string Csv(const std::string& text) {
  if (text.find_first_of(",\"\n\r") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

std::string Cell(const json& v) {
  if (v.is_null()) return "";
  if (v.is_string()) return Csv(v.get<std::string>());
  if (v.is_boolean()) return v.get<bool>() ? "True" : "False";
  return Csv(v.dump());
}

class Table {
 public:
  void Add(const Row& row) {
    for (const auto& [name, value] : row) {
      if (!index_.count(name)) {
        index_[name] = columns_.size();
        columns_.push_back(name);
      }
    }
  }
  void WriteHeader(std::ostream& out) const {
    for (size_t i = 0; i < columns_.size(); ++i) out << (i ? "," : "") << Csv(columns_[i]);
    out << "\n";
  }
  void WriteRow(const Row& row, std::ostream& out) const {
    std::vector<const json*> cells(columns_.size(), nullptr);
    for (const auto& [name, value] : row) cells[index_.at(name)] = &value;
    for (size_t i = 0; i < cells.size(); ++i) out << (i ? "," : "") << (cells[i] ? Cell(*cells[i]) : "");
    out << "\n";
  }

 private:
  std::vector<std::string> columns_;
  std::map<std::string, size_t> index_;
};

Row CellRow(const json& cell, size_t index) {
  Row row;
  row.emplace_back("cell", index);
  // What the cell is first (its params and description), then its
  // statistics.
  json described = json::object();
  WriteCellDescription(CellDescriptionFromJson(cell), &described);
  for (const char* key : {"params", "detector", "faults_per_trial", "trials"}) {
    if (!cell.contains(key)) continue;
    Flatten(described.contains(key) ? described[key] : cell[key], key, &row);
  }
  for (const auto& item : cell.items()) {
    const std::string& key = item.key();
    if (key == "state" || key == "errors" || key == "params" || key == "detector" ||
        key == "faults_per_trial" || key == "trials") {
      continue;
    }
    Flatten(item.value(), key, &row);
  }
  return row;
}

Row TrialRow(const json& line) {
  Row row;
  for (const char* key : {"cell", "trial", "seed", "status", "error"}) {
    row.emplace_back(key, line.contains(key) ? line[key] : json(nullptr));
  }
  for (const char* key : {"params", "draws", "metrics", "solver"}) {
    if (line.contains(key) && line[key].is_object()) Flatten(line[key], key, &row);
  }
  return row;
}

}  // namespace

void WriteSummaryCsv(const json& summary, std::ostream& out) {
  Table table;
  const json& cells = summary.at("cells");
  for (size_t c = 0; c < cells.size(); ++c) table.Add(CellRow(cells[c], c));
  table.WriteHeader(out);
  for (size_t c = 0; c < cells.size(); ++c) table.WriteRow(CellRow(cells[c], c), out);
}

long long WriteTrialsCsv(const std::string& trials_file, std::ostream& out) {
  Table table;
  const long long skipped = ReadTrialLines(
      trials_file, [&](const json& line, long long) { table.Add(TrialRow(line)); });
  table.WriteHeader(out);
  ReadTrialLines(trials_file,
                 [&](const json& line, long long) { table.WriteRow(TrialRow(line), out); });
  return skipped;
}

}  // namespace usvdmpc
