#include "usvdmpc/mc/sweep.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <functional>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include <map>
#include <mutex>

#include "usvdmpc/base/rng.h"
#include "usvdmpc/io/run_output.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/mc/evaluator.h"
#include "usvdmpc/mc/meta.h"
#include "usvdmpc/mc/resume.h"
#include "usvdmpc/mc/summary.h"
#include "usvdmpc/mc/sweep_runner.h"
#include "mc/trials_file.h"

namespace usvdmpc {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;
namespace fs = std::filesystem;

::testing::AssertionResult HasSubstr(const std::string& text, const std::string& part) {
  if (text.find(part) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "\"" << text << "\" does not contain \"" << part << "\"";
}

SweepSpec Parse(const std::string& text) {
  return SweepFromJson(ordered_json::parse(text), "test_sweep.json",
                       USVDMPC_SOURCE_DIR "/experiments");
}

// Parses and validates `text`; returns the InputError it must raise.
InputError ExpectSweepError(const std::string& text) {
  try {
    ValidateSweep(Parse(text));
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError for " << text;
  return InputError("", "", "");
}

// A short scenario (few steps) with a link fault and a gust, so that trials
// are quick but exercise detection, the random streams and the metrics.
const char* kSmallSweep = R"({
  "name": "small",
  "scenario": {"steps": 8, "disturbance": {"gust": {"std": 0.05}},
               "faults": [{"type": "bias", "link": [2, 4], "start": 3, "end": 6,
                           "magnitude": 1.0, "direction": 1.5707963267948966}]},
  "seed": 2024,
  "trials": 3,
  "grid": {"pv.sigma": [0.3, 0.8], "algorithm": ["dmpc_pv", "decentralized"]},
  "random": {"faults[0].start": {"uniform_int": [2, 4]},
             "faults[0].magnitude": {"uniform": [0.5, 1.5]},
             "disturbance.current.speed": {"uniform": [0.0, 0.1]}}
})";

// The summary without what may differ between runs of the same trials:
// meta (threads, wall time) and every solve time.
json Deterministic(json summary) {
  summary.erase("meta");
  for (json& cell : summary["cells"]) {
    cell.erase("solve_time_us");
    cell.erase("cpu_time_us");
    for (const char* layer : {"upper", "lower"}) cell["state"]["solver"][layer].erase("wall_us");
    cell["state"].erase("timing");
  }
  return summary;
}

// A run that keeps every trial record (tests only: a sweep keeps none).
struct Collected {
  SweepResult result;
  std::map<long long, TrialRecord> records;  // by flat index
  json Summary(const SweepSpec& spec) const {
    SweepRunInfo info;
    info.threads = result.threads;
    info.trials_run = result.trials_run;
    info.complete = result.complete;
    return SweepSummaryJson(spec, result.accumulators, result.stopped_by_rule, info);
  }
  std::map<long long, json> Metrics() const {
    std::map<long long, json> out;
    for (const auto& [i, r] : records) {
      out[i] = r.status == TrialStatus::kCompleted ? TrialMetricsJson(r.metrics) : json();
    }
    return out;
  }
};

Collected RunCollecting(const SweepSpec& spec, SweepRunOptions options) {
  Collected c;
  std::mutex mutex;
  options.on_trial = [&](const TrialRecord& r, const TrialTiming&) {
    std::lock_guard<std::mutex> lock(mutex);
    c.records[r.cell * spec.trials + r.trial] = r;
  };
  c.result = RunSweep(spec, options);
  return c;
}

TEST(SweepParseTest, UnknownScenarioPathIsNamed) {
  const InputError e = ExpectSweepError(
      R"({"scenario": "paper.json", "seed": 1, "trials": 1, "grid": {"pv.sigmaa": [0.1]}})");
  EXPECT_EQ(e.file(), "test_sweep.json");
  EXPECT_EQ(e.json_path(), "grid[\"pv.sigmaa\"]");
  EXPECT_TRUE(HasSubstr(e.what(), "unknown scenario path"));

  const InputError r = ExpectSweepError(
      R"({"scenario": "paper.json", "seed": 1, "trials": 1,
          "random": {"faults[0].onset": {"uniform_int": [1, 2]}}})");
  EXPECT_EQ(r.json_path(), "random[\"faults[0].onset\"]");
}

TEST(SweepParseTest, BadDrawsAndKeysAreNamed) {
  const std::string head = R"({"scenario": "paper.json", "seed": 1, "trials": 2, )";
  struct Case {
    std::string body, path;
  };
  const std::vector<Case> cases = {
      {R"("random": {"pv.sigma": {"uniform": [0.9, 0.1]}}})", "random[\"pv.sigma\"].uniform"},
      {R"("random": {"pv.sigma": {"uniform": [0.1]}}})", "random[\"pv.sigma\"].uniform"},
      {R"("random": {"pv.sigma": {"uniform": [0.1, "x"]}}})", "random[\"pv.sigma\"].uniform[1]"},
      {R"("random": {"horizon.np": {"uniform_int": [3, 4.5]}}})",
       "random[\"horizon.np\"].uniform_int[1]"},
      {R"("random": {"pv.sigma": {"normal": [0.5, -0.1]}}})", "random[\"pv.sigma\"].normal[1]"},
      {R"("random": {"algorithm": {"choice": []}}})", "random[\"algorithm\"].choice"},
      {R"("random": {"algorithm": {"choice": "vertices"}}})", "random[\"algorithm\"].choice"},
      {R"("random": {"pv.sigma": {"beta": [1, 2]}}})", "random[\"pv.sigma\"].beta"},
      {R"("random": {"pv.sigma": {"uniform": [0, 1], "normal": [0, 1]}}})", "random[\"pv.sigma\"]"},
      {R"("grid": {"pv.sigma": []}})", "grid[\"pv.sigma\"]"},
      {R"("grid": {"pv.sigma": [0.5]}, "random": {"pv.sigma": {"uniform": [0, 1]}}})",
       "random[\"pv.sigma\"]"},
      {R"("grids": {}})", "grids"},
  };
  for (const Case& c : cases) {
    const InputError e = ExpectSweepError(head + c.body);
    EXPECT_EQ(e.json_path(), c.path) << c.body << " -> " << e.what();
  }
  EXPECT_EQ(ExpectSweepError(R"({"scenario": "paper.json", "seed": -1, "trials": 1})").json_path(),
            "seed");
  EXPECT_EQ(ExpectSweepError(R"({"scenario": "paper.json", "seed": 1, "trials": 0})").json_path(),
            "trials");
  EXPECT_EQ(ExpectSweepError(R"({"seed": 1, "trials": 1})").json_path(), "scenario");
  EXPECT_EQ(ExpectSweepError(R"({"scenario": "no_such.json", "seed": 1, "trials": 1})").json_path(),
            "scenario");
}

TEST(SweepValidateTest, InvalidCellNamesTheGridValue) {
  // N_c = 6 > N_p = 5 in the second cell.
  const InputError e = ExpectSweepError(
      R"({"scenario": "paper.json", "seed": 1, "trials": 1, "grid": {"horizon.nc": [3, 6]}})");
  EXPECT_EQ(e.json_path(), "grid[\"horizon.nc\"][1]");
  EXPECT_TRUE(HasSubstr(e.what(), "cell 1"));
}

TEST(SweepValidateTest, DrawBoundThatBreaksTheScenarioIsNamed) {
  // Onset up to 40, but the fault ends at 30.
  const InputError e = ExpectSweepError(R"({
    "scenario": "paper_faults.json", "seed": 1, "trials": 1,
    "random": {"faults[0].start": {"uniform_int": [5, 40]}}})");
  EXPECT_EQ(e.json_path(), "random[\"faults[0].start\"].uniform_int[1]");
  EXPECT_TRUE(HasSubstr(e.what(), "faults[0].end"));
}

// Every ready sweep (experiments/*_sweep.json), so that a new one is checked
// without being listed here.
TEST(SweepValidateTest, ShippedSweepsAreValid) {
  int sweeps = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(std::string(USVDMPC_SOURCE_DIR "/experiments"))) {
    const std::string name = entry.path().filename().string();
    if (name.size() < 11 || name.compare(name.size() - 11, 11, "_sweep.json") != 0) continue;
    SCOPED_TRACE(entry.path().string());
    EXPECT_NO_THROW(ValidateSweep(LoadSweep(entry.path().string())));
    ++sweeps;
  }
  EXPECT_GE(sweeps, 9);
}

TEST(SweepCellsTest, CartesianProductInFileOrderLastKeyFastest) {
  // "pv.sigma" sorts after "algorithm": file order, not alphabetical order,
  // decides which key varies fastest.
  const SweepSpec spec = Parse(R"({"scenario": "paper.json", "seed": 1, "trials": 1,
      "grid": {"pv.sigma": [0.2, 0.4], "algorithm": ["dmpc_pv", "dmpc_no_pv", "decentralized"]}})");
  ASSERT_EQ(CellCount(spec), 6);
  const std::vector<json> expected = {{{"pv.sigma", 0.2}, {"algorithm", "dmpc_pv"}},
                                      {{"pv.sigma", 0.2}, {"algorithm", "dmpc_no_pv"}},
                                      {{"pv.sigma", 0.2}, {"algorithm", "decentralized"}},
                                      {{"pv.sigma", 0.4}, {"algorithm", "dmpc_pv"}},
                                      {{"pv.sigma", 0.4}, {"algorithm", "dmpc_no_pv"}},
                                      {{"pv.sigma", 0.4}, {"algorithm", "decentralized"}}};
  for (long long c = 0; c < 6; ++c) {
    EXPECT_EQ(CellParams(spec, c), expected[static_cast<size_t>(c)]) << c;
    const Scenario s = ScenarioFromJson(CellDocument(spec, c), "cell");
    EXPECT_EQ(s.pv.sigma, expected[static_cast<size_t>(c)]["pv.sigma"].get<double>());
    EXPECT_STREQ(ToString(s.algorithm),
                 expected[static_cast<size_t>(c)]["algorithm"].get<std::string>().c_str());
  }
}

TEST(SweepCellsTest, AListOfGridsIsTheUnionOfTheirProducts) {
  const SweepSpec spec = Parse(R"({"scenario": "paper.json", "seed": 1, "trials": 2,
      "grid": [{"pv.detector": ["threshold"], "pv.sigma": [0.2, 0.5]},
               {"pv.detector": ["cusum"], "pv.cusum.threshold": [0.3, 0.6, 0.9]}],
      "random": {"disturbance.gust.std": {"uniform": [0, 0.02]}}})");
  ValidateSweep(spec);
  ASSERT_EQ(CellCount(spec), 5);
  // Every cell's params hold every sub-grid's keys, the base value (here the
  // default) where its own sub-grid does not set one.
  EXPECT_EQ(CellParams(spec, 0), json({{"pv.detector", "threshold"},
                                       {"pv.sigma", 0.2},
                                       {"pv.cusum.threshold", 0.5}}));
  EXPECT_EQ(CellParams(spec, 3), json({{"pv.detector", "cusum"},
                                       {"pv.sigma", 0.5},
                                       {"pv.cusum.threshold", 0.6}}));
  EXPECT_EQ(LocateCell(spec, 4).grid, 1u);
  EXPECT_EQ(LocateCell(spec, 4).coordinates, (std::vector<size_t>{0, 2}));
  const Scenario cusum = ScenarioFromJson(CellDocument(spec, 4), "cell");
  EXPECT_EQ(cusum.pv.detector, DetectorKind::kCusum);
  EXPECT_EQ(cusum.pv.cusum.threshold, 0.9);
  // One seed, the same trials: trial k's draws are those of every cell.
  for (uint64_t k = 0; k < 2; ++k) {
    EXPECT_EQ(MakeTrialDocument(spec, 0, k).draws, MakeTrialDocument(spec, 4, k).draws);
  }
  // Errors name the sub-grid.
  const InputError e = ExpectSweepError(R"({"scenario": "paper.json", "seed": 1, "trials": 1,
      "grid": [{"pv.sigma": [0.2]}, {"pv.cusum.thresold": [0.3]}]})");
  EXPECT_EQ(e.json_path(), "grid[1][\"pv.cusum.thresold\"]");
  EXPECT_EQ(ExpectSweepError(R"({"scenario": "paper.json", "seed": 1, "trials": 1, "grid": []})")
                .json_path(),
            "grid");
  EXPECT_EQ(ExpectSweepError(R"({"scenario": "paper.json", "seed": 1, "trials": 1,
      "grid": [{"horizon.nc": [3]}, {"horizon.nc": [6]}]})").json_path(),
            "grid[1][\"horizon.nc\"][0]");
}

TEST(SweepCellsTest, TheHashIgnoresTrialsButNothingElse) {
  const SweepSpec a = Parse(kSmallSweep);
  SweepSpec more = a;
  more.trials = 50;
  EXPECT_EQ(SweepHash(a), SweepHash(more));
  SweepSpec other = a;
  other.seed += 1;
  EXPECT_NE(SweepHash(a), SweepHash(other));
  SweepSpec sigma = a;
  sigma.grids[0].axes[0].values[0] = 0.31;
  EXPECT_NE(SweepHash(a), SweepHash(sigma));
}

TEST(SweepDrawsTest, DeterministicPerSeedAndTrialAndTheSameInEveryCell) {
  const SweepSpec spec = Parse(kSmallSweep);
  std::set<std::string> distinct;
  for (uint64_t k = 0; k < 20; ++k) {
    const std::vector<json> draws = DrawValues(spec, k);
    EXPECT_EQ(draws, DrawValues(spec, k));  // a pure function of (seed, k)
    distinct.insert(json(draws).dump());
    for (long long c = 0; c < CellCount(spec); ++c) {
      const TrialDocument doc = MakeTrialDocument(spec, c, k);
      EXPECT_EQ(doc.draws["faults[0].start"], draws[0]);
      EXPECT_EQ(doc.draws["faults[0].magnitude"], draws[1]);
      EXPECT_EQ(doc.scenario["faults"][0]["start"], draws[0]);
      EXPECT_EQ(doc.scenario["disturbance"]["current"]["speed"], draws[2]);
      // The rest of the base stays as it was.
      EXPECT_EQ(doc.scenario["faults"][0]["end"], 6);
      EXPECT_EQ(doc.scenario["disturbance"]["gust"]["std"], 0.05);
    }
    EXPECT_GE(draws[0].get<int>(), 2);
    EXPECT_LE(draws[0].get<int>(), 4);
    EXPECT_GE(draws[1].get<double>(), 0.5);
    EXPECT_LT(draws[1].get<double>(), 1.5);
  }
  EXPECT_GT(distinct.size(), 15u);  // the trials do differ

  SweepSpec other_seed = spec;
  other_seed.seed += 1;
  EXPECT_NE(DrawValues(other_seed, 0), DrawValues(spec, 0));
}

TEST(SweepDrawsTest, UniformIntReachesBothBounds) {
  const SweepSpec spec = Parse(R"({"scenario": "paper.json", "seed": 5, "trials": 1,
      "random": {"horizon.np": {"uniform_int": [4, 6]}}})");
  std::set<int> seen;
  for (uint64_t k = 0; k < 200; ++k) seen.insert(DrawValues(spec, k)[0].get<int>());
  EXPECT_EQ(seen, (std::set<int>{4, 5, 6}));
}

TEST(SweepDrawsTest, UniformIntOverTheFullInt64RangeDoesNotOverflow) {
  // The range hi - lo + 1 is 2^64 here: computed in signed arithmetic it
  // overflows (UBSan), and the midpoint ValidateSweep probes overflows too.
  const int64_t lo = std::numeric_limits<int64_t>::min(), hi = std::numeric_limits<int64_t>::max();
  Rng rng(1, 2, StreamKind::kDraws);
  bool negative = false, positive = false;
  for (int i = 0; i < 200; ++i) {
    const int64_t x = rng.UniformInt(lo, hi);
    negative = negative || x < 0;
    positive = positive || x > 0;
  }
  EXPECT_TRUE(negative && positive);
  for (int i = 0; i < 50; ++i) {
    const int64_t top = rng.UniformInt(hi - 1, hi), bottom = rng.UniformInt(lo, lo + 1);
    EXPECT_TRUE(top == hi - 1 || top == hi);
    EXPECT_TRUE(bottom == lo || bottom == lo + 1);
    EXPECT_EQ(rng.UniformInt(hi, hi), hi);
  }
  const SweepSpec spec = Parse(R"({"scenario": "paper_faults.json", "seed": 5, "trials": 1,
      "random": {"faults[0].start": {"uniform_int": [-9223372036854775808, 9223372036854775807]}}})");
  EXPECT_TRUE(DrawValues(spec, 0)[0].is_number_integer());
  // Out of the scenario's range, so bad input, named: not undefined behaviour.
  const InputError e = ExpectSweepError(R"({"scenario": "paper_faults.json", "seed": 5, "trials": 1,
      "random": {"faults[0].start": {"uniform_int": [-9223372036854775808, 9223372036854775807]}}})");
  EXPECT_TRUE(HasSubstr(e.json_path(), "random[\"faults[0].start\"]")) << e.what();
}

TEST(SweepDrawsTest, ChoiceEdgesDrawsOnlyLinksOfTheBaseTopology) {
  // A topology other than the default, so that the draw must read the base.
  const SweepSpec spec = Parse(R"({
    "scenario": {"topology": {"edges": [[1,2],[1,3],[2,4],[3,4],[3,5],[4,6],[5,6]],
                              "backups": {}},
                 "faults": [{"type": "bias", "link": [1, 2], "start": 5, "end": 9,
                             "magnitude": 1}]},
    "seed": 9, "trials": 1,
    "random": {"faults[0].link": {"choice": "edges"}}})");
  ValidateSweep(spec);
  const std::set<std::string> edges = {"[1,2]", "[1,3]", "[2,4]", "[3,4]",
                                       "[3,5]", "[4,6]", "[5,6]"};
  std::set<std::string> seen;
  for (uint64_t k = 0; k < 300; ++k) {
    const std::string link = DrawValues(spec, k)[0].dump();
    EXPECT_TRUE(edges.count(link)) << link;
    seen.insert(link);
  }
  EXPECT_EQ(seen, edges);  // and every edge comes up
}

TEST(SweepDrawsTest, GridCanSwitchAFaultOffWithoutChangingTheDraws) {
  const SweepSpec spec = Parse(R"({
    "scenario": "paper.json", "seed": 3, "trials": 1,
    "grid": {"faults": [[], [{"type": "bias", "link": [2, 4], "start": 17, "end": 30,
                              "magnitude": 1.0}]]},
    "random": {"faults[0].start": {"uniform_int": [10, 20]},
               "disturbance.current.speed": {"uniform": [0, 0.2]}}})");
  ValidateSweep(spec);
  const TrialDocument off = MakeTrialDocument(spec, 0, 4);
  const TrialDocument on = MakeTrialDocument(spec, 1, 4);
  EXPECT_EQ(off.scenario["faults"], json::array());
  EXPECT_EQ(off.not_applied, std::vector<std::string>{"faults[0].start"});
  EXPECT_EQ(on.scenario["faults"][0]["start"], on.draws["faults[0].start"]);
  EXPECT_EQ(off.draws, on.draws);
  EXPECT_EQ(off.scenario["disturbance"], on.scenario["disturbance"]);
}

TEST(SweepRunTest, SummaryIndependentOfThreadsAndOrder) {
  const SweepSpec spec = Parse(kSmallSweep);
  ValidateSweep(spec);
  SweepRunOptions one, two, reversed;
  one.threads = 1;
  two.threads = 2;
  reversed.threads = 2;
  for (long long i = TotalTrials(spec); i-- > 0;) reversed.only.push_back(i);

  const Collected r1 = RunCollecting(spec, one);
  const Collected r2 = RunCollecting(spec, two);
  const Collected rr = RunCollecting(spec, reversed);
  EXPECT_EQ(r2.result.threads, 2);
  for (const Collected* r : {&r1, &r2, &rr}) {
    ASSERT_EQ(r->records.size(), 12u);
    for (const auto& [i, t] : r->records) EXPECT_EQ(t.status, TrialStatus::kCompleted) << t.error;
  }
  const json s1 = r1.Summary(spec);
  EXPECT_EQ(Deterministic(s1).dump(), Deterministic(r2.Summary(spec)).dump());
  EXPECT_EQ(Deterministic(s1).dump(), Deterministic(rr.Summary(spec)).dump());
  EXPECT_EQ(r1.Metrics(), rr.Metrics());

  // A subset, in a scrambled order, gives the same trials as the full run.
  SweepRunOptions subset;
  subset.threads = 2;
  subset.only = {10, 1, 7, 4};
  const Collected rs = RunCollecting(spec, subset);
  EXPECT_EQ(rs.result.trials_run, 4);
  const std::map<long long, json> full = r1.Metrics(), part = rs.Metrics();
  ASSERT_EQ(part.size(), 4u);
  for (long long i : subset.only) EXPECT_EQ(part.at(i), full.at(i));

  // The summary's shape (SPEC §13).
  EXPECT_EQ(s1["schema"], "usvdmpc.summary/2");
  EXPECT_EQ(s1["complete"], true);
  for (const char* key :
       {"version", "git_commit", "compiler", "build_type", "ceres_version", "eigen_version",
        "threads", "trials", "trials_run", "wall_seconds", "trials_per_second", "seed",
        "sweep_hash", "shard"}) {
    EXPECT_TRUE(s1["meta"].contains(key)) << key;
  }
  EXPECT_EQ(s1["meta"]["trials"], 12);
  EXPECT_EQ(s1["meta"]["seed"], 2024);
  ASSERT_EQ(s1["cells"].size(), 4u);
  const json& pv = s1["cells"][0];
  EXPECT_EQ(pv["params"], json({{"pv.sigma", 0.3}, {"algorithm", "dmpc_pv"}}));
  EXPECT_EQ(pv["detector"], "threshold");
  EXPECT_EQ(pv["trials"], 3);
  EXPECT_EQ(pv["detection"]["faults"], 3);
  EXPECT_TRUE(pv["detection"]["rate"].is_number());
  EXPECT_EQ(pv["detection"]["ci95"].size(), 2u);
  EXPECT_TRUE(pv["detection"]["late"]["rate"].is_number());
  EXPECT_EQ(pv["solve_time_us"]["upper"]["count"], 3 * 8 * 6);  // trials × steps × vessels
  EXPECT_EQ(pv["cpu_time_us"]["per_step"]["count"], 3 * 8);  // trials × steps
  const json& decentralized = s1["cells"][1];
  EXPECT_TRUE(decentralized["detector"].is_null());
  EXPECT_TRUE(decentralized["detection"]["rate"].is_null());
  EXPECT_TRUE(decentralized["detection"]["false_alarm_rate"].is_null());
  EXPECT_EQ(decentralized["detection"]["faults"], 3);
  // ROC: σ is a grid key; one curve for the cells with post-verification,
  // points in σ order, false alarms from the same cells (no twins here).
  ASSERT_EQ(s1["roc"].size(), 1u);
  EXPECT_EQ(s1["roc"][0]["detector"], "threshold");
  EXPECT_EQ(s1["roc"][0]["params"], json({{"algorithm", "dmpc_pv"}}));
  EXPECT_EQ(s1["roc"][0]["false_alarms_from"], "the same cells");
  EXPECT_EQ(s1["roc"][0]["points"][0]["threshold"], 0.3);
  EXPECT_EQ(s1["roc"][0]["points"][1]["threshold"], 0.8);
  EXPECT_EQ(s1["roc"][0]["points"][1]["cell"], 2);
}

TEST(SweepRunTest, JointlyInvalidDrawsAreCountedNotFatal) {
  // Bounds and midpoints are each valid (start 3 with end 5..8, end 6 with
  // start 2..5), but start = 5 with end = 5 is not: such trials are invalid.
  const SweepSpec spec = Parse(R"({
    "scenario": {"steps": 4, "faults": [{"type": "bias", "link": [2, 4], "start": 2, "end": 3,
                                         "magnitude": 1}]},
    "seed": 11, "trials": 40,
    "random": {"faults[0].start": {"uniform_int": [2, 5]},
               "faults[0].end": {"uniform_int": [5, 8]}}})");
  ValidateSweep(spec);
  long long expected_invalid = 0;
  for (uint64_t k = 0; k < 40; ++k) {
    const std::vector<json> d = DrawValues(spec, k);
    expected_invalid += d[1].get<int>() <= d[0].get<int>() ? 1 : 0;
  }
  ASSERT_GT(expected_invalid, 0);  // the seed was chosen so that some are
  SweepRunOptions options;
  options.threads = 2;
  const json summary = RunCollecting(spec, options).Summary(spec);
  EXPECT_EQ(summary["cells"][0]["invalid_trials"], expected_invalid);
  EXPECT_EQ(summary["cells"][0]["trials"], 40 - expected_invalid);  // the rates' denominator
  EXPECT_EQ(summary["cells"][0]["failed_trials"], 0);
  EXPECT_TRUE(HasSubstr(summary["cells"][0]["errors"][0]["message"], "faults[0].end"));
}

class SweepFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::path(::testing::TempDir()) /
           ("usvdmpc_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Write(const std::string& name, const std::string& text) const {
    const fs::path path = dir_ / name;
    std::ofstream(path) << text;
    return path.string();
  }
  // Runs the CLI; returns its exit status.
  int Cli(const std::string& arguments) const {
    const std::string command =
        std::string(USVDMPC_CLI) + " " + arguments + " > " + (dir_ / "cli.log").string() + " 2>&1";
    const int status = std::system(command.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  fs::path dir_;
};

TEST_F(SweepFilesTest, TrialsLinesReplayExactly) {
  const std::string sweep = Write("small.json", kSmallSweep);
  const std::string lines = (dir_ / "trials.jsonl").string();
  const std::string out = (dir_ / "summary.json").string();
  ASSERT_EQ(Cli("sweep " + sweep + " --out " + out + " --trials-out " + lines +
                " --threads 2 --no-progress"),
            0);

  std::ifstream in(lines);
  std::vector<json> records;
  for (std::string text; std::getline(in, text);) records.push_back(json::parse(text));
  ASSERT_EQ(records.size(), 12u);
  // In (cell, trial) order at the end, whatever order they finished in.
  for (size_t i = 0; i < records.size(); ++i) {
    EXPECT_EQ(records[i]["cell"].get<size_t>() * 3 + records[i]["trial"].get<size_t>(), i);
    EXPECT_EQ(records[i]["schema"], "usvdmpc.trial/2");
    EXPECT_EQ(records[i]["sweep_hash"], ReadJsonFile(out)["meta"]["sweep_hash"]);
  }
  // Paired comparisons: trial k carries the same draws in every cell.
  for (const json& r : records) {
    EXPECT_EQ(r["draws"], records[r["trial"].get<size_t>()]["draws"]);
    EXPECT_EQ(r["sweep"], fs::absolute(sweep).lexically_normal().string());
  }
  EXPECT_EQ(records[5]["cell"], 1);
  EXPECT_EQ(records[5]["trial"], 2);

  for (long long line : {1, 6, 12}) {
    const ReplayTrial replay = LoadReplay(lines, line);
    TrialWorkspace workspace;
    const TrialResult again = RunTrial(replay.scenario, replay.options, &workspace);
    EXPECT_EQ(TrialMetricsJson(again.metrics), records[static_cast<size_t>(line - 1)]["metrics"])
        << "line " << line;
    // The metrics read back from the line are the trial's, exactly.
    EXPECT_EQ(TrialMetricsJson(TrialMetricsFromJson(records[static_cast<size_t>(line - 1)]["metrics"], "t")),
              records[static_cast<size_t>(line - 1)]["metrics"]);
  }
  EXPECT_THROW(LoadReplay(lines, 13), InputError);

  // And through the command line.
  const std::string replayed = (dir_ / "replay.json").string();
  ASSERT_EQ(Cli("run --replay " + lines + ":6 --out " + replayed + " --quiet"), 0);
  EXPECT_EQ(ReadJsonFile(replayed)["metrics"], records[5]["metrics"]);
}

TEST_F(SweepFilesTest, CliRejectsABadSweepBeforeAnyTrialRuns) {
  // A million trials per cell: running even a fraction of them would take
  // hours, so a prompt exit 2 with no output shows nothing ran.
  const std::string bad =
      Write("bad.json", std::string(R"({"scenario": ")") + USVDMPC_SOURCE_DIR +
                            R"(/experiments/paper.json", "seed": 1, "trials": 1000000,
                "grid": {"pv.sigma": [0.5], "horizon.npp": [5]}})");
  const std::string out = (dir_ / "summary.json").string();
  EXPECT_EQ(Cli("sweep " + bad + " --out " + out + " --trials-out " + out + "l --no-progress"), 2);
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(out + "l"));
  std::ifstream log(dir_ / "cli.log");
  const std::string text{std::istreambuf_iterator<char>(log), std::istreambuf_iterator<char>()};
  EXPECT_TRUE(HasSubstr(text, "bad.json: grid[\"horizon.npp\"]"));

  EXPECT_EQ(Cli("validate " + bad), 2);
  EXPECT_EQ(Cli("validate " + std::string(USVDMPC_SOURCE_DIR "/experiments/sigma_sweep.json")), 0);
}

TEST_F(SweepFilesTest, HostileSweepFilesAndTrialsLinesAreInputErrors) {
  const auto error = [](const std::function<void()>& load) {
    try {
      load();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no InputError");
  };
  const std::string deep = std::string(150000, '[') + std::string(150000, ']');
  // The crash of the review: the description was copied (recursively)
  // before its type was checked.
  const std::string deep_sweep = Write(
      "deep.json", R"({"scenario": "x.json", "seed": 1, "trials": 1, "description": )" + deep + "}");
  EXPECT_TRUE(HasSubstr(error([&] { LoadSweep(deep_sweep); }),
                        deep_sweep + ": lists and objects nested deeper than 64 levels (line 1"));
  const std::string huge = Write("huge.json", "{\"scenario\": {}, \"seed\": 1,\n \"trials\": 1e999}");
  EXPECT_TRUE(HasSubstr(error([&] { LoadSweep(huge); }),
                        huge + ": trials: the number 1e999 is out of double's range (line 2"));
  // A base scenario file with the same problem names that file.
  Write("deep_base.json", "{\"name\": " + deep + "}");
  const std::string based = Write("based.json", R"({"scenario": "deep_base.json", "seed": 1, "trials": 1})");
  EXPECT_TRUE(HasSubstr(error([&] { LoadSweep(based); }), "deep_base.json: lists and objects"));

  const std::string lines =
      Write("t.jsonl", "{\"seed\": 1, \"trial\": 0, \"scenario\": {\"name\": " + deep + "}}\n" +
                           "{\"seed\": 1, \"trial\": 0, \"scenario\": {\"dt\": 1e999}}\n");
  EXPECT_TRUE(HasSubstr(error([&] { LoadReplay(lines, 1); }), lines + ":1: lists and objects"));
  EXPECT_TRUE(HasSubstr(error([&] { LoadReplay(lines, 2); }),
                        lines + ":2: scenario.dt: the number 1e999 is out of double's range"));
  EXPECT_TRUE(HasSubstr(error([&] { LoadReplay("/dev/zero", 1); }), "not a regular file"));
  // Reading trial lines (resume, merge, export) skips such lines as it
  // skips torn ones.
  long long seen = 0;
  ReadTrialLines(lines, [&](const json&, long long) { ++seen; });
  EXPECT_EQ(seen, 0);
}

// A crash can leave a torn last line; resuming appends to the file, and a
// line appended right after the torn bytes would be glued to them and lost.
TEST_F(SweepFilesTest, AJournalReopenedForAppendCutsATornLastLine) {
  const std::string a = "{\"cell\": 0, \"trial\": 0}", b = "{\"cell\": 0, \"trial\": 1}";
  const std::string path = Write("t.jsonl", a + "\n{\"cell\": 0, \"tri");
  {
    TrialsJournal journal(path, /*truncate=*/false);
    journal.Append(b);
    journal.Close();
  }
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text, a + "\n" + b + "\n");
  long long seen = 0;
  ReadTrialLines(path, [&](const json&, long long) { ++seen; });
  EXPECT_EQ(seen, 2);

  // Nothing to cut: a complete file, an empty one, a missing one, and a
  // file with no newline at all (only a torn line) is cut to nothing.
  EXPECT_EQ(CutTornTail(path), 0);
  EXPECT_EQ(CutTornTail(Write("empty.jsonl", "")), 0);
  EXPECT_EQ(CutTornTail((dir_ / "missing.jsonl").string()), 0);
  const std::string torn_only = Write("torn.jsonl", "{\"cell\"");
  EXPECT_EQ(CutTornTail(torn_only), 7);
  EXPECT_EQ(fs::file_size(torn_only), 0u);
  // A torn tail longer than one read block.
  const std::string long_tail = Write("long.jsonl", a + "\n" + std::string(10000, 'x'));
  EXPECT_EQ(CutTornTail(long_tail), 10000);
  EXPECT_EQ(fs::file_size(long_tail), a.size() + 1);
}

TEST_F(SweepFilesTest, CliSweepWritesSummaryAndTrials) {
  const std::string sweep = Write("small.json", kSmallSweep);
  const std::string out = (dir_ / "summary.json").string();
  const std::string lines = (dir_ / "trials.jsonl").string();
  ASSERT_EQ(Cli("sweep " + sweep + " --out " + out + " --trials-out " + lines +
                " --threads 2 --trials 2 --no-progress"),
            0);
  const json summary = ReadJsonFile(out);
  EXPECT_EQ(summary["meta"]["trials"], 8);
  EXPECT_EQ(summary["sweep"]["trials"], 2);
  EXPECT_EQ(summary["cells"][0]["trials"], 2);
  std::ifstream in(lines);
  EXPECT_EQ(std::count(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>(), '\n'),
            8);
}

// Resume (mc/resume.h): the trials an earlier run wrote are taken back and
// the rest run, and the summary is an uninterrupted run's.
TEST_F(SweepFilesTest, ResumeTakesBackTheWrittenTrialsAndRunsTheRest) {
  const SweepSpec spec = Parse(kSmallSweep);
  ValidateSweep(spec);
  const std::string lines = (dir_ / "trials.jsonl").string();
  {
    SweepRunOptions first;
    first.threads = 2;
    first.only = {0, 5, 7, 11};
    const TrialLineWriter writer(spec);
    EXPECT_EQ(writer.sweep_hash(), SweepHash(spec));
    TrialsJournal journal(lines, /*truncate=*/true);
    first.on_trial = [&](const TrialRecord& record, const TrialTiming&) {
      const ordered_json line = writer.Line(record);
      EXPECT_EQ(line.dump(), TrialLineJson(spec, record).dump());
      journal.Append(line.dump());
    };
    RunSweep(spec, first);
    journal.Append("damage from outside");
    journal.Close();
  }
  std::vector<CellAccumulator> cells(static_cast<size_t>(CellCount(spec)));
  TrialSet done(TotalTrials(spec));
  const ResumeResult resumed = ResumeFromTrials(lines, spec, Shard(), &done, &cells);
  EXPECT_EQ(resumed.resumed, 4);
  EXPECT_EQ(resumed.skipped_lines, 1);
  for (long long i = 0; i < TotalTrials(spec); ++i) {
    EXPECT_EQ(done.Contains(i), i == 0 || i == 5 || i == 7 || i == 11) << i;
  }
  SweepRunOptions rest;
  rest.threads = 2;
  rest.done = &done;
  Collected resumed_run;
  resumed_run.result = RunSweep(spec, rest, cells);
  EXPECT_EQ(resumed_run.result.trials_run, 8);
  SweepRunOptions whole;
  whole.threads = 1;
  EXPECT_EQ(Deterministic(resumed_run.Summary(spec)).dump(),
            Deterministic(RunCollecting(spec, whole).Summary(spec)).dump());

  // A shard takes back only its own trials (flat index mod 2 = 1).
  std::vector<CellAccumulator> shard_cells(static_cast<size_t>(CellCount(spec)));
  TrialSet shard_done(TotalTrials(spec));
  Shard odd;
  odd.index = 1;
  odd.count = 2;
  EXPECT_EQ(ResumeFromTrials(lines, spec, odd, &shard_done, &shard_cells).resumed, 3);
  EXPECT_FALSE(shard_done.Contains(0));

  // The lines of another sweep (another seed) are refused, naming the line.
  SweepSpec other = spec;
  other.seed = 7;
  std::vector<CellAccumulator> other_cells(static_cast<size_t>(CellCount(other)));
  TrialSet other_done(TotalTrials(other));
  try {
    ResumeFromTrials(lines, other, Shard(), &other_done, &other_cells);
    ADD_FAILURE() << "no InputError for another sweep's lines";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), lines + ":1");
    EXPECT_EQ(e.json_path(), "sweep_hash");
  }
  // A missing file resumes nothing.
  EXPECT_EQ(ResumeFromTrials((dir_ / "missing.jsonl").string(), spec, Shard(), &other_done,
                             &other_cells)
                .resumed,
            0);
}

// `meta` is written by one function (mc/meta.h): a summary and a merged
// summary carry its build and run keys, the allocator included.
TEST(SweepSummaryTest, MetaIsTheCommonBlockInSummaryAndMerge) {
  const SweepSpec spec = Parse(kSmallSweep);
  const std::vector<CellAccumulator> cells(static_cast<size_t>(CellCount(spec)));
  SweepRunInfo info;
  info.threads = 3;
  info.wall_seconds = 2.0;
  const json summary = SweepSummaryJson(spec, cells, {}, info);
  const json run_meta = MetaJson(3, 2.0, spec.seed);
  for (const auto& [key, value] : run_meta.items()) EXPECT_EQ(summary["meta"][key], value) << key;
  EXPECT_TRUE(summary["meta"]["allocator"].is_string());
  const json merged = MergeSummaries({summary}, {"a.json"});
  const json merge_meta = MetaJson(nullptr, 2.0, spec.seed);
  for (const auto& [key, value] : merge_meta.items()) EXPECT_EQ(merged["meta"][key], value) << key;
  EXPECT_EQ(merged["meta"]["sweep_hash"], SweepHash(spec));
}

// The one evaluator (mc/evaluator.h): a record is its trial's own RunTrial,
// whichever of the evaluator's workspaces runs it and whatever ran there
// before; an invalid scenario and an exception are records, not throws.
TEST(TrialEvaluatorTest, ARecordIsTheTrialsOwnWhateverRanBefore) {
  const SweepSpec spec = Parse(kSmallSweep);
  TrialEvaluator evaluator;
  TrialResult result;
  const TrialRecord first = evaluator.EvaluateSweepTrial(spec, 2, 1, &result);
  ASSERT_EQ(first.status, TrialStatus::kCompleted) << first.error;
  EXPECT_EQ(first.cell, 2);
  EXPECT_EQ(first.trial, 1);

  const Scenario scenario =
      ScenarioFromJson(MakeTrialDocument(spec, 2, 1).scenario, spec.source);
  TrialOptions options;
  options.seed = spec.seed;
  options.trial_index = 1;
  options.record_trace = false;
  TrialWorkspace fresh;
  const TrialResult direct = RunTrial(scenario, options, &fresh);
  const json expected = TrialMetricsJson(direct.metrics);
  EXPECT_EQ(TrialMetricsJson(first.metrics), expected);
  EXPECT_EQ(first.upper.solves, TotalsOf(direct.upper).solves);
  EXPECT_EQ(first.lower.iterations, TotalsOf(direct.lower).iterations);
  EXPECT_EQ(result.formation_error, direct.formation_error);

  // Another cell's trial warms the pooled workspace; the point again, and
  // the same point from its scenario, give the same record.
  EXPECT_EQ(evaluator.EvaluateSweepTrial(spec, 1, 0).status, TrialStatus::kCompleted);
  EXPECT_EQ(TrialMetricsJson(evaluator.EvaluateSweepTrial(spec, 2, 1).metrics), expected);
  const TrialRecord from_scenario = evaluator.Evaluate(TrialPoint{2, 1, spec.seed}, scenario);
  EXPECT_EQ(TrialMetricsJson(from_scenario.metrics), expected);
  // Another seed is another trial.
  EXPECT_NE(TrialMetricsJson(evaluator.Evaluate(TrialPoint{2, 1, spec.seed + 1}, scenario).metrics),
            expected);

  const TrialRecord invalid = evaluator.Evaluate(
      TrialPoint{0, 0, 1}, [] { return ScenarioFromJson(json{{"steps", -1}}, "x.json"); });
  EXPECT_EQ(invalid.status, TrialStatus::kInvalid);
  EXPECT_TRUE(HasSubstr(invalid.error, "steps: "));
  const TrialRecord failed = evaluator.Evaluate(
      TrialPoint{0, 3, 1}, []() -> Scenario { throw std::runtime_error("boom"); });
  EXPECT_EQ(failed.status, TrialStatus::kFailed);
  EXPECT_EQ(failed.error, "boom");
  EXPECT_EQ(failed.trial, 3);
}

}  // namespace
}  // namespace usvdmpc
