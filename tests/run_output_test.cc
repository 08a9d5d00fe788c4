// The run document (io/run_output.h, SPEC §13 `usvdmpc.run/2`) of a short
// trial: the schema's keys, one formation error per step, SPEC's 1-based
// vessel ids where the trial's records hold 0-based indices, and the metrics
// as TrialMetricsJson writes them.
#include <fstream>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "usvdmpc/io/run_output.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc {
namespace {

using nlohmann::json;

// Every message 2 -> 4 is lost: with the paper's drop timeout of 1, 4
// declares 2 -> 4 failed at step 0 and activates its backup 5 -> 4.
class RunOutputTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scenario_ = new Scenario(ScenarioFromJson(
        {{"steps", 6}, {"network", {{"links", {{{"link", {2, 4}}, {"loss", 1.0}}}}}}}, "test"));
    options_.seed = 5;
    options_.trial_index = 2;
    TrialWorkspace ws;
    result_ = new TrialResult(RunTrial(*scenario_, options_, &ws));
    doc_ = new json(RunToJson(*scenario_, options_, *result_));
  }
  static void TearDownTestSuite() {
    delete doc_;
    delete result_;
    delete scenario_;
  }
  static Scenario* scenario_;
  static TrialOptions options_;
  static TrialResult* result_;
  static json* doc_;
};

Scenario* RunOutputTest::scenario_ = nullptr;
TrialOptions RunOutputTest::options_;
TrialResult* RunOutputTest::result_ = nullptr;
json* RunOutputTest::doc_ = nullptr;

TEST_F(RunOutputTest, HasEveryKeyTheSchemaRequiresAndNoOther) {
  std::ifstream in(USVDMPC_SOURCE_DIR "/analysis/schemas/usvdmpc.run-2.schema.json");
  ASSERT_TRUE(in) << "the run schema";
  const json schema = json::parse(in);
  for (const json& key : schema.at("required")) {
    EXPECT_TRUE(doc_->contains(key.get<std::string>())) << key;
  }
  // The schema allows no other key (additionalProperties false).
  for (const auto& item : doc_->items()) {
    EXPECT_TRUE(schema.at("properties").contains(item.key())) << item.key();
  }
  EXPECT_EQ(doc_->at("schema"), "usvdmpc.run/2");
  EXPECT_EQ(doc_->at("seed"), 5);
  EXPECT_EQ(doc_->at("trial"), 2);
}

TEST_F(RunOutputTest, OneFormationErrorAndOneRecordPerStep) {
  ASSERT_EQ(result_->steps_run, 6);
  EXPECT_EQ(doc_->at("steps_run"), 6);
  ASSERT_EQ(doc_->at("formation_error").size(), 6u);
  for (size_t t = 0; t < 6; ++t) {
    EXPECT_DOUBLE_EQ(doc_->at("formation_error")[t].get<double>(), result_->formation_error[t]);
  }
  EXPECT_EQ(doc_->at("shape_error").size(), 6u);
  const json& vessels = doc_->at("vessels");
  ASSERT_EQ(vessels.size(), 6u);
  for (const json& v : vessels) {
    EXPECT_EQ(v.at("pose").size(), 6u);
    EXPECT_EQ(v.at("residuals").size(), 6u);
  }
}

TEST_F(RunOutputTest, VesselIdsAreOneBasedWhereTheRecordsAreZeroBased) {
  // The record: 0-based indices (vessel 2 is 1, vessel 4 is 3, vessel 5 is 4).
  ASSERT_EQ(result_->declarations.size(), 1u);
  EXPECT_EQ(result_->declarations[0].sender, 1);
  EXPECT_EQ(result_->declarations[0].receiver, 3);

  const json& events = doc_->at("events");
  int declared = 0, switched = 0;
  for (const json& e : events) {
    if (e.at("type") == "link_declared_failed") {
      ++declared;
      EXPECT_EQ(e.at("step"), 0);
      EXPECT_EQ(e.at("sender"), 2);
      EXPECT_EQ(e.at("receiver"), 4);
      EXPECT_TRUE(e.at("residual").is_null());  // a missing message: nothing verified
    } else if (e.at("type") == "backup_activated") {
      ++switched;
      EXPECT_EQ(e.at("sender"), 5);
      EXPECT_EQ(e.at("receiver"), 4);
    }
  }
  EXPECT_EQ(declared, 1);
  EXPECT_EQ(switched, 1);

  const json& vessels = doc_->at("vessels");
  for (size_t i = 0; i < vessels.size(); ++i) EXPECT_EQ(vessels[i].at("id"), i + 1);
  // Vessel 4 hears only its backup 5 (2 -> 4 loses everything).
  for (const json& step : vessels[3].at("residuals")) {
    ASSERT_EQ(step.size(), 1u);
    EXPECT_EQ(step[0].at("sender"), 5);
  }
  // Vessel 5 verifies 2 and 3.
  for (const json& step : vessels[4].at("residuals")) {
    ASSERT_EQ(step.size(), 2u);
    EXPECT_EQ(step[0].at("sender"), 2);
    EXPECT_EQ(step[1].at("sender"), 3);
  }
}

TEST_F(RunOutputTest, MetricsAreTheTrialMetricsDocument) {
  EXPECT_EQ(doc_->at("metrics"), TrialMetricsJson(result_->metrics));
  // The loss counts as one false alarm (no fault in the scenario).
  EXPECT_EQ(doc_->at("metrics").at("false_alarms"), 1);
}

}  // namespace
}  // namespace usvdmpc
