// The detectors of SPEC §8.3 on hand-made residual sequences, and end to end
// on the paper scenario with a stealthy ramp.
#include <algorithm>
#include <cmath>
#include <iterator>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "usvdmpc/agent/detector.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc {
namespace {

using nlohmann::json;

PvConfig WithDetector(DetectorKind kind) {
  PvConfig pv;
  pv.detector = kind;
  return pv;
}

TEST(DetectorTest, ThresholdTripsAtSigma) {
  PvConfig pv = WithDetector(DetectorKind::kThreshold);
  pv.sigma = 0.5;
  auto d = MakeDetector(pv);
  EXPECT_FALSE(d->Observe(0.4999999));
  EXPECT_TRUE(d->Observe(0.5));
  EXPECT_DOUBLE_EQ(d->statistic(), 0.5);
}

TEST(DetectorTest, CusumAccumulatesWhatExceedsTheDriftAndNeverGoesNegative) {
  PvConfig pv = WithDetector(DetectorKind::kCusum);
  pv.cusum.drift = 0.1;
  pv.cusum.threshold = 0.5;
  auto d = MakeDetector(pv);
  // g: max(0, 0 + 0.05 - 0.1) = 0, then 0.2, 0.4, then 0.35 (r = 0.05), then
  // 0.55 >= 0.5.
  EXPECT_FALSE(d->Observe(0.05));
  EXPECT_DOUBLE_EQ(d->statistic(), 0.0);
  EXPECT_FALSE(d->Observe(0.3));
  EXPECT_NEAR(d->statistic(), 0.2, 1e-15);
  EXPECT_FALSE(d->Observe(0.3));
  EXPECT_NEAR(d->statistic(), 0.4, 1e-15);
  EXPECT_FALSE(d->Observe(0.05));
  EXPECT_NEAR(d->statistic(), 0.35, 1e-15);
  EXPECT_TRUE(d->Observe(0.3));
  EXPECT_NEAR(d->statistic(), 0.55, 1e-15);
}

TEST(DetectorTest, CusumIgnoresResidualsBelowTheDriftForever) {
  PvConfig pv = WithDetector(DetectorKind::kCusum);
  auto d = MakeDetector(pv);
  for (int t = 0; t < 10000; ++t) ASSERT_FALSE(d->Observe(0.0999));
  EXPECT_DOUBLE_EQ(d->statistic(), 0.0);
}

TEST(DetectorTest, WindowSumsTheSquaresOfTheLastWResiduals) {
  PvConfig pv = WithDetector(DetectorKind::kWindow);
  pv.window.length = 3;
  pv.window.threshold = 0.5;
  auto d = MakeDetector(pv);
  EXPECT_FALSE(d->Observe(0.4));  // 0.16 (fewer than W so far)
  EXPECT_FALSE(d->Observe(0.4));  // 0.32
  EXPECT_FALSE(d->Observe(0.3));  // 0.41
  EXPECT_NEAR(d->statistic(), 0.41, 1e-15);
  EXPECT_FALSE(d->Observe(0.3));  // the first 0.16 leaves: 0.16 + 0.09 + 0.09
  EXPECT_NEAR(d->statistic(), 0.34, 1e-15);
  EXPECT_TRUE(d->Observe(0.6));  // 0.09 + 0.09 + 0.36
  EXPECT_NEAR(d->statistic(), 0.54, 1e-15);
}

TEST(DetectorTest, AWindowOfOneIsAThresholdOnTheSquare) {
  PvConfig pv = WithDetector(DetectorKind::kWindow);
  pv.window.length = 1;
  pv.window.threshold = 0.25;
  auto d = MakeDetector(pv);
  EXPECT_FALSE(d->Observe(0.49));
  EXPECT_TRUE(d->Observe(0.5));
  EXPECT_FALSE(d->Observe(0.1));  // nothing remembered beyond W
}

TEST(DetectorTest, EachDetectorIsItsOwnState) {
  const PvConfig pv = WithDetector(DetectorKind::kCusum);
  auto a = MakeDetector(pv), b = MakeDetector(pv);
  a->Observe(0.4);
  EXPECT_GT(a->statistic(), 0.0);
  EXPECT_DOUBLE_EQ(b->statistic(), 0.0);
}

// A ramp growing by 0.2 L per step on 2->4 from step 17 to 30: once each
// shifted message is accepted the residual is about 0.2 < sigma, so the
// paper's threshold sees it only when the ramp stops (the jump back); CUSUM
// with drift 0.1 and h = 0.5 declares it while it is active.
TEST(DetectorTest, CusumCatchesAStealthyRampWhileActiveTheThresholdOnlyLate) {
  Scenario s = LoadScenario(USVDMPC_SOURCE_DIR "/experiments/paper.json");
  FaultConfig ramp;
  ramp.type = FaultType::kRamp;
  ramp.link = {2, 4};
  ramp.start = 17;
  ramp.end = 30;
  ramp.magnitude = 0.2;
  s.faults = {ramp};
  TrialWorkspace ws;
  TrialOptions options;
  options.record_trace = false;

  s.pv.detector = DetectorKind::kThreshold;
  const TrialResult threshold = RunTrial(s, options, &ws);
  ASSERT_EQ(threshold.metrics.faults.size(), 1u);
  EXPECT_FALSE(threshold.metrics.faults[0].detected);
  EXPECT_TRUE(threshold.metrics.faults[0].detected_late);
  EXPECT_EQ(threshold.metrics.faults[0].late_after_end, 0);

  s.pv.detector = DetectorKind::kCusum;
  const TrialResult cusum = RunTrial(s, options, &ws);
  EXPECT_TRUE(cusum.metrics.faults[0].detected);
  ASSERT_TRUE(cusum.metrics.faults[0].detection_delay.has_value());
  // g grows by about 0.2 - 0.1 per step after the first (whose residual is
  // also 0.2): declared on the 5th to 6th corrupted message.
  EXPECT_GE(*cusum.metrics.faults[0].detection_delay, 3);
  EXPECT_LE(*cusum.metrics.faults[0].detection_delay, 6);
  EXPECT_EQ(cusum.metrics.false_alarms, 0);

  s.faults.clear();
  for (DetectorKind kind : {DetectorKind::kCusum, DetectorKind::kWindow}) {
    s.pv.detector = kind;
    EXPECT_EQ(RunTrial(s, options, &ws).metrics.false_alarms, 0) << ToString(kind);
  }
}

// The descriptor table (USVDMPC_DETECTORS, model/scenario.h) is what the
// names, threshold keys, thresholds and factories read: each row's name
// reads back as its kind, its key is where the scenario writer puts the
// value its accessor reads, and its factory makes a detector of that
// threshold.
TEST(DetectorTableTest, EachRowsNameKeyThresholdAndFactoryAgree) {
  Scenario s;
  s.pv.sigma = 0.11;
  s.pv.cusum.threshold = 0.22;
  s.pv.cusum.drift = 0.0;
  s.pv.window.threshold = 0.33;
  s.pv.window.length = 1;
  const json doc = ScenarioToJson(s);
  std::set<std::string> names, keys;
  for (const DetectorDescriptor& d : kDetectorDescriptors) {
    SCOPED_TRACE(d.name);
    EXPECT_TRUE(names.insert(d.name).second);
    EXPECT_TRUE(keys.insert(d.threshold_key).second);
    EXPECT_STREQ(ToString(d.kind), d.name);
    EXPECT_EQ(DetectorKindFromName(d.name), d.kind);
    EXPECT_EQ(&DescriptorOf(d.kind), &d);
    // The key's value in the written scenario is the accessor's.
    std::string pointer = std::string("/") + d.threshold_key;
    std::replace(pointer.begin(), pointer.end(), '.', '/');
    EXPECT_EQ(doc.at(json::json_pointer(pointer)).get<double>(), d.threshold(s.pv));
    // For these parameters (no drift, a window of one) each test trips when
    // r (or r^2) reaches the threshold.
    s.pv.detector = d.kind;
    const double trip = d.kind == DetectorKind::kWindow ? std::sqrt(d.threshold(s.pv))
                                                        : d.threshold(s.pv);
    EXPECT_FALSE(MakeDetector(s.pv)->Observe(trip * 0.99));
    EXPECT_TRUE(MakeDetector(s.pv)->Observe(trip * 1.01));
  }
  EXPECT_EQ(names.size(), kDetectorCount);
  EXPECT_FALSE(DetectorKindFromName("sprt").has_value());
  EXPECT_FALSE(DetectorKindFromName("").has_value());
}

// The scenario reader accepts every name of the table (and names them all
// when it refuses one), so a detector added to the table without the reader
// fails here.
TEST(DetectorTableTest, TheScenarioReaderKnowsEveryDetector) {
  for (const DetectorDescriptor& d : kDetectorDescriptors) {
    const Scenario s =
        ScenarioFromJson(json{{"pv", {{"detector", d.name}}}}, "detector_test.json");
    EXPECT_EQ(s.pv.detector, d.kind) << d.name;
  }
  try {
    ScenarioFromJson(json{{"pv", {{"detector", "sprt"}}}}, "detector_test.json");
    FAIL() << "\"sprt\" accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.json_path(), "pv.detector");
    for (const DetectorDescriptor& d : kDetectorDescriptors) {
      EXPECT_NE(e.message().find(std::string("\"") + d.name + "\""), std::string::npos)
          << e.message();
    }
  }
}

// The parameter list (USVDMPC_DETECTOR_PARAMETERS) against the scenario
// writer and reader: the writer's detector keys under pv are the list's
// fields, each at the value its accessor reads; the reader sets each field
// and refuses a value outside its range at the field's path.
TEST(DetectorTableTest, TheParameterListAgreesWithTheScenarioReaderAndWriter) {
  PvConfig pv;
  double value = 2.0;
  for (const DetectorParameter& p : kDetectorParameters) p.set(&pv, value++);
  Scenario s;
  s.pv = pv;
  const json written = ScenarioToJson(s)["pv"];
  std::set<std::string> leaves;
  for (const auto& item : written.items()) {
    if (!item.value().is_object()) {
      leaves.insert(item.key());
      continue;
    }
    for (const auto& inner : item.value().items()) leaves.insert(item.key() + "." + inner.key());
  }
  std::set<std::string> fields;
  for (const DetectorParameter& p : kDetectorParameters) {
    SCOPED_TRACE(p.field);
    fields.insert(p.field);
    std::string pointer = std::string("/") + p.field;
    std::replace(pointer.begin(), pointer.end(), '.', '/');
    EXPECT_EQ(written.at(json::json_pointer(pointer)).get<double>(), p.get(pv));

    const std::string path = std::string("pv.") + p.field;
    const auto read = [&](double x) {
      json doc = json::object();
      // An integer field as an integer (the reader refuses 7.0 for a count).
      doc[json::json_pointer("/pv" + pointer)] =
          p.range == DetectorParameter::Range::kWindowLength ? json(static_cast<long long>(x))
                                                             : json(x);
      return ScenarioFromJson(doc, "detector_test.json").pv;
    };
    EXPECT_EQ(p.get(read(7.0)), 7.0);
    // The range's edge inside it is accepted, the one outside refused.
    const double edge = p.range == DetectorParameter::Range::kPositive      ? 1e-9
                        : p.range == DetectorParameter::Range::kNonNegative ? 0.0
                                                                            : WindowConfig::kMaxLength;
    EXPECT_EQ(p.get(read(edge)), edge);
    const double refused = p.range == DetectorParameter::Range::kPositive      ? 0.0
                           : p.range == DetectorParameter::Range::kNonNegative ? -0.5
                                                                               : WindowConfig::kMaxLength + 1;
    try {
      read(refused);
      ADD_FAILURE() << refused << " accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.json_path(), path);
    }
  }
  // pv's own keys apart, the writer writes the detectors' parameters only.
  for (const char* own : {"gain", "residual", "detector", "drop_timeout"}) leaves.erase(own);
  EXPECT_EQ(leaves, fields);
  // Each detector's threshold is one of its parameters.
  for (const DetectorDescriptor& d : kDetectorDescriptors) {
    EXPECT_TRUE(std::any_of(std::begin(kDetectorParameters), std::end(kDetectorParameters),
                            [&](const DetectorParameter& p) {
                              return p.kind == d.kind &&
                                     std::string("pv.") + p.field == d.threshold_key;
                            }))
        << d.name;
  }
  // One limit: the reader's window cap is the model's.
  EXPECT_EQ(kMaxDetectorWindow, WindowConfig::kMaxLength);
}

}  // namespace
}  // namespace usvdmpc
