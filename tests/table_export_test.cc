// `usvdmpc export` (mc/table_export.h): hand-made summary cells and trial
// lines against the exact CSV a spreadsheet or pandas reads, with dotted
// column names, quoting (RFC 4180) and empty cells for missing values.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "mc/table_export.h"

namespace usvdmpc {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

TEST(SummaryCsvTest, OneRowPerCellWithDottedColumnsAndCiSplitIntoLoAndHi) {
  const json summary = json::parse(R"({
    "cells": [
      {"params": {"pv.sigma": 0.05}, "detector": "threshold", "faults_per_trial": 1,
       "trials": 8, "success": {"rate": 0.75, "ci95": [0.4, 0.93]},
       "state": {"kept": "out"}, "errors": 0},
      {"params": {"pv.sigma": 0.1}, "detector": "cusum", "faults_per_trial": 1,
       "trials": 8, "success": {"rate": 1.0, "ci95": [0.63, 1.0]}, "errors": 0}
    ]})");
  std::ostringstream out;
  WriteSummaryCsv(summary, out);
  const std::vector<std::string> lines = Lines(out.str());
  ASSERT_EQ(lines.size(), 3u) << out.str();
  // What the cell is first, then its statistics; the mergeable state and
  // the error count are not statistics.
  EXPECT_EQ(lines[0],
            "cell,params.pv.sigma,detector,faults_per_trial,trials,success.ci95_lo,"
            "success.ci95_hi,success.rate");
  EXPECT_EQ(lines[1], "0,0.05,threshold,1,8,0.4,0.93,0.75");
  EXPECT_EQ(lines[2], "1,0.1,cusum,1,8,0.63,1.0,1.0");
}

TEST(SummaryCsvTest, AColumnACellLacksIsEmptyAndNullIsEmpty) {
  const json summary = json::parse(R"({
    "cells": [
      {"params": {"pv.sigma": 0.05}, "detection": {"delay_p50": 2}},
      {"params": {"pv.sigma": 0.1}, "detection": {"delay_p50": null}},
      {"params": {"pv.sigma": 0.2}}
    ]})");
  std::ostringstream out;
  WriteSummaryCsv(summary, out);
  const std::vector<std::string> lines = Lines(out.str());
  ASSERT_EQ(lines.size(), 4u) << out.str();
  EXPECT_EQ(lines[0], "cell,params.pv.sigma,detection.delay_p50");
  EXPECT_EQ(lines[1], "0,0.05,2");
  EXPECT_EQ(lines[2], "1,0.1,");
  EXPECT_EQ(lines[3], "2,0.2,");
}

class TrialsCsvTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::path(::testing::TempDir()) /
           (std::string("usvdmpc_table_export_") + info->name() + "_" +
            std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Write(const std::string& text) {
    const std::string path = (dir_ / "trials.jsonl").string();
    std::ofstream(path) << text;
    return path;
  }
  fs::path dir_;
};

TEST_F(TrialsCsvTest, FixedColumnsFirstThenParamsAndMetricsWithFaultsIndexed) {
  const std::string path = Write(
      R"({"cell": 0, "trial": 3, "seed": 7, "status": "ok", "params": {"pv.sigma": 0.05},)"
      R"( "metrics": {"success": true, "faults": [{"detected": true, "onset": 12}]}})"
      "\n");
  std::ostringstream out;
  EXPECT_EQ(WriteTrialsCsv(path, out), 0);
  const std::vector<std::string> lines = Lines(out.str());
  ASSERT_EQ(lines.size(), 2u) << out.str();
  EXPECT_EQ(lines[0],
            "cell,trial,seed,status,error,params.pv.sigma,metrics.faults[0].detected,"
            "metrics.faults[0].onset,metrics.success");
  // No error: empty; booleans as pandas spells them.
  EXPECT_EQ(lines[1], "0,3,7,ok,,0.05,True,12,True");
}

TEST_F(TrialsCsvTest, ACommaOrAQuoteIsQuotedAndASkippedLineIsCounted) {
  const std::string path = Write(
      R"({"cell": 1, "trial": 0, "seed": 2, "status": "error", "error": "nc: 25, \"max 20\""})"
      "\n"
      "[1, 2]\n"
      R"({"cell": 1, "trial": 1, "seed": 2, "status": "ok"})"
      "\n");
  std::ostringstream out;
  EXPECT_EQ(WriteTrialsCsv(path, out), 1);  // the list is no trial line
  const std::vector<std::string> lines = Lines(out.str());
  ASSERT_EQ(lines.size(), 3u) << out.str();
  EXPECT_EQ(lines[0], "cell,trial,seed,status,error");
  EXPECT_EQ(lines[1], R"(1,0,2,error,"nc: 25, ""max 20""")");
  EXPECT_EQ(lines[2], "1,1,2,ok,");
}

}  // namespace
}  // namespace usvdmpc
