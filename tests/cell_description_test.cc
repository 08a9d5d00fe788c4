// The typed description of a sweep's cell (src/mc/cell_description.h),
// computed once from the cell's resolved scenario: what the summary, the ROC
// and the CSV export read.
#include "mc/cell_description.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>
#include <vector>

#include "mc/table_export.h"
#include "usvdmpc/mc/summary.h"

namespace usvdmpc {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;

SweepSpec Parse(const std::string& text) {
  return SweepFromJson(ordered_json::parse(text), "test_sweep.json",
                       USVDMPC_SOURCE_DIR "/experiments");
}

// Cells: threshold 0.3, cusum 0.7 (both dmpc_pv), then the same two under
// dmpc_no_pv (no detector), on CyberShip II (lengths in m) with a ramp and a
// bias.
const char* kSweep = R"({
  "scenario": {"steps": 8, "vessel": "cybership2",
               "faults": [{"type": "ramp", "link": [2, 4], "start": 3, "end": 6, "magnitude": 0.1},
                          {"type": "bias", "link": [1, 2], "start": 3, "end": 6, "magnitude": 0.1}]},
  "seed": 1, "trials": 1,
  "grid": [{"algorithm": ["dmpc_pv", "dmpc_no_pv"], "pv.detector": ["threshold"], "pv.sigma": [0.3]},
           {"algorithm": ["dmpc_pv", "dmpc_no_pv"], "pv.detector": ["cusum"], "pv.cusum.threshold": [0.7]}]
})";

TEST(CellDescriptionTest, FromTheResolvedScenario) {
  const SweepSpec spec = Parse(kSweep);
  ASSERT_EQ(CellCount(spec), 4);
  const CellDescription threshold = DescribeCell(spec, 0);
  ASSERT_TRUE(threshold.detector.has_value());
  EXPECT_EQ(*threshold.detector, DetectorKind::kThreshold);
  EXPECT_STREQ(threshold.threshold_key(), "pv.sigma");
  EXPECT_EQ(threshold.threshold, 0.3);
  EXPECT_EQ(threshold.algorithm, Algorithm::kDmpcPv);
  EXPECT_EQ(threshold.faults_per_trial, 2);
  EXPECT_EQ(threshold.fault_types, (std::vector<FaultType>{FaultType::kRamp, FaultType::kBias}));
  EXPECT_EQ(threshold.length_unit, "m");  // the preset's unit

  const CellDescription no_pv = DescribeCell(spec, 1);
  EXPECT_EQ(no_pv.algorithm, Algorithm::kDmpcNoPv);
  EXPECT_FALSE(no_pv.detector.has_value());
  EXPECT_EQ(no_pv.threshold_key(), nullptr);
  EXPECT_FALSE(no_pv.threshold.has_value());

  const CellDescription cusum = DescribeCell(spec, 2);
  EXPECT_EQ(cusum.detector, DetectorKind::kCusum);
  EXPECT_STREQ(cusum.threshold_key(), "pv.cusum.threshold");
  EXPECT_EQ(cusum.threshold, 0.7);
}

TEST(CellDescriptionTest, NoDetectorWhenADrawChoosesIt) {
  for (const char* path : {"algorithm", "pv.detector"}) {
    SCOPED_TRACE(path);
    json doc = json::parse(kSweep);
    doc["grid"] = {{"pv.sigma", {0.3}}};
    doc["random"] = {{path, {{"choice", std::string(path) == "algorithm"
                                            ? json::array({"dmpc_pv", "decentralized"})
                                            : json::array({"threshold", "cusum"})}}}};
    const CellDescription d = DescribeCell(Parse(doc.dump()), 0);
    EXPECT_FALSE(d.detector.has_value());
    EXPECT_EQ(d.algorithm.has_value(), std::string(path) != "algorithm");
    EXPECT_EQ(d.faults_per_trial, 2);
  }
}

TEST(CellDescriptionTest, TheSummaryCellCarriesItAndReadsBack) {
  const SweepSpec spec = Parse(kSweep);
  const json cell = CellSummaryJson(spec, 2, CellAccumulator(), false);
  EXPECT_EQ(cell["detector"], "cusum");
  EXPECT_EQ(cell["faults_per_trial"], 2);
  EXPECT_EQ(cell["length_unit"], "m");
  EXPECT_TRUE(CellSummaryJson(spec, 1, CellAccumulator(), false)["detector"].is_null());
  const CellDescription back = CellDescriptionFromJson(cell);
  EXPECT_EQ(back.detector, DetectorKind::kCusum);
  EXPECT_EQ(back.faults_per_trial, 2);
  EXPECT_EQ(back.length_unit, "m");
  // A name this build does not know is no detector (and so no ROC curve).
  json foreign = cell;
  foreign["detector"] = "sprt";
  EXPECT_FALSE(CellDescriptionFromJson(foreign).detector.has_value());
}

TEST(CellDescriptionTest, TheCsvExportsTheDescriptionFirst) {
  const SweepSpec spec = Parse(kSweep);
  json summary = {{"cells", json::array()}};
  for (long long c = 0; c < 2; ++c) {
    summary["cells"].push_back(CellSummaryJson(spec, c, CellAccumulator(), false));
  }
  std::ostringstream csv;
  WriteSummaryCsv(summary, csv);
  // RFC 4180 fields: quoted ones (grid_keys, a list) hold commas.
  const auto split = [](const std::string& line) {
    std::vector<std::string> fields(1);
    bool quoted = false;
    for (size_t i = 0; i < line.size(); ++i) {
      const char c = line[i];
      if (c == '"' && quoted && i + 1 < line.size() && line[i + 1] == '"') {
        fields.back() += c;
        ++i;
      } else if (c == '"') {
        quoted = !quoted;
      } else if (c == ',' && !quoted) {
        fields.emplace_back();
      } else {
        fields.back() += c;
      }
    }
    return fields;
  };
  std::istringstream lines(csv.str());
  std::vector<std::vector<std::string>> rows;
  for (std::string line; std::getline(lines, line);) rows.push_back(split(line));
  ASSERT_EQ(rows.size(), 3u);
  const std::vector<std::string>& header = rows[0];
  const auto column = [&](const std::string& name) {
    return static_cast<size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  // After the params, the description, then the statistics in key order.
  const size_t detector = column("detector");
  ASSERT_LT(detector + 2, header.size());
  EXPECT_EQ(header[detector - 1], "params.pv.sigma");
  EXPECT_EQ(header[detector + 1], "faults_per_trial");
  EXPECT_EQ(header[detector + 2], "trials");
  EXPECT_LT(column("length_unit"), header.size());
  EXPECT_EQ(rows[1][detector], "threshold");
  EXPECT_EQ(rows[2][detector], "");  // dmpc_no_pv: none
  EXPECT_EQ(rows[1][detector + 1], "2");
  EXPECT_EQ(rows[1][column("length_unit")], "m");
}

}  // namespace
}  // namespace usvdmpc
