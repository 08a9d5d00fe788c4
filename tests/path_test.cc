// Curved reference paths (`reference.path`): the geometry of segments and
// arcs, the scenario keys, and the closed loop through turns.
#include "usvdmpc/model/path.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc {
namespace {

constexpr double kPi = 3.14159265358979323846;

PathPiece Straight(double length) {
  PathPiece p;
  p.type = PathPieceType::kStraight;
  p.length = length;
  return p;
}

PathPiece Arc(double radius, double angle) {
  PathPiece p;
  p.type = PathPieceType::kArc;
  p.radius = radius;
  p.angle = angle;
  return p;
}

void ExpectNear(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double tol = 1e-12) {
  EXPECT_NEAR(a.x(), b.x(), tol);
  EXPECT_NEAR(a.y(), b.y(), tol);
}

TEST(ReferencePathTest, QuarterArcsToTheLeftAndRight) {
  const ReferencePath left({0, 0}, 0.0, {Arc(10, kPi / 2)});
  const double quarter = 10 * kPi / 2;
  EXPECT_NEAR(left.length(), quarter, 1e-12);
  ExpectNear(left.Position(quarter), {10, 10});
  EXPECT_NEAR(left.Heading(quarter), kPi / 2, 1e-12);
  ExpectNear(left.Position(quarter / 2), {10 * std::sin(kPi / 4), 10 * (1 - std::cos(kPi / 4))});
  EXPECT_DOUBLE_EQ(left.Curvature(1.0), 0.1);
  // Beyond the end: straight on along the final heading, no curvature.
  ExpectNear(left.Position(quarter + 5), {10, 15});
  EXPECT_EQ(left.Curvature(quarter + 5), 0.0);

  const ReferencePath right({0, 0}, 0.0, {Arc(10, -kPi / 2)});
  ExpectNear(right.Position(quarter), {10, -10});
  EXPECT_NEAR(right.Heading(quarter), -kPi / 2, 1e-12);
  EXPECT_DOUBLE_EQ(right.Curvature(1.0), -0.1);
}

TEST(ReferencePathTest, StartsAtTheReferenceAndIsContinuous) {
  const ReferencePath path({2, 8}, 0.3,
                           {Straight(30), Arc(10, kPi / 2), Straight(24), Arc(7, -kPi), Straight(5)});
  ExpectNear(path.Position(0), {2, 8});
  EXPECT_EQ(path.Heading(0), 0.3);
  // Position and heading continuous across every joint; speed 1 along s.
  for (double joint : {30.0, 30 + 5 * kPi, 54 + 5 * kPi, 54 + 12 * kPi}) {
    const double e = 1e-7;
    EXPECT_LT((path.Position(joint + e) - path.Position(joint - e)).norm(), 2.0000001 * e);
    EXPECT_NEAR(path.Heading(joint + e), path.Heading(joint - e), 1e-6);
  }
  // The total heading change is the sum of the arcs'.
  EXPECT_NEAR(path.Heading(path.length() + 1), 0.3 + kPi / 2 - kPi, 1e-12);
}

TEST(ReferencePathTest, FourQuarterArcsCloseTheCircle) {
  const ReferencePath path({5, -3}, 1.0, {Arc(4, kPi / 2), Arc(4, kPi / 2), Arc(4, kPi / 2),
                                          Arc(4, kPi / 2)});
  ExpectNear(path.Position(path.length()), {5, -3}, 1e-12);
  // Every point is 4 from the centre, which is 4 to the left of the start.
  const Eigen::Vector2d centre = Eigen::Vector2d(5, -3) + 4 * Eigen::Vector2d(-std::sin(1.0),
                                                                               std::cos(1.0));
  for (double s = 0; s < path.length(); s += 0.7) {
    EXPECT_NEAR((path.Position(s) - centre).norm(), 4.0, 1e-12) << s;
  }
}

// A lawn-mower pattern: legs of 40 joined by half circles of diameter 8,
// alternately to the left and right, ends 3 legs over, heading back.
TEST(ReferencePathTest, LawnMowerLegsAreParallelAndSpaced) {
  const ReferencePath path({0, 0}, 0.0,
                           {Straight(40), Arc(4, kPi), Straight(40), Arc(4, -kPi), Straight(40),
                            Arc(4, kPi), Straight(40)});
  const double leg = 40, turn = 4 * kPi;
  ExpectNear(path.Position(leg), {40, 0});
  ExpectNear(path.Position(2 * leg + turn), {0, 8}, 1e-11);
  ExpectNear(path.Position(3 * leg + 2 * turn), {40, 16}, 1e-11);
  ExpectNear(path.Position(4 * leg + 3 * turn), {0, 24}, 1e-11);
  EXPECT_NEAR(std::cos(path.Heading(4 * leg + 3 * turn)), -1.0, 1e-12);
}

TEST(ReferencePathTest, NoPiecesIsTheStraightLine) {
  const ReferencePath path({2, 8}, 0.5, {});
  EXPECT_TRUE(path.straight());
  ExpectNear(path.Position(10), Eigen::Vector2d(2, 8) + 10 * Eigen::Vector2d(std::cos(0.5),
                                                                              std::sin(0.5)));
}

std::string Experiment(const std::string& name) {
  return std::string(USVDMPC_SOURCE_DIR) + "/experiments/" + name;
}

TEST(ReferencePathTest, ScenarioKeysAreCheckedByPath) {
  const Scenario s = LoadScenario(Experiment("paper_turns.json"));
  ASSERT_EQ(s.reference.path.size(), 5u);
  EXPECT_EQ(s.reference.path[1].type, PathPieceType::kArc);
  EXPECT_EQ(s.reference.path[1].radius, 10.0);
  std::string why;
  EXPECT_TRUE(IsValidScenarioPath("reference.path[1].radius", &why)) << why;
  EXPECT_TRUE(IsValidScenarioPath("reference.path", &why)) << why;
  const std::vector<std::pair<std::string, std::string>> bad = {
      {R"(reference.path=[{"type": "straight", "length": -1}])", "reference.path[0].length"},
      {R"(reference.path=[{"type": "arc", "radius": 5}])", "reference.path[0].angle"},
      {R"(reference.path=[{"type": "straight", "length": 3}, {"type": "spiral"}])",
       "reference.path[1].type"},
      {R"(reference.path=[{"type": "arc", "radius": 5, "angle": 0}])", "reference.path[0].angle"},
      {R"(reference.path=[{"type": "straight", "length": 3, "radius": 2}])",
       "reference.path[0].radius"},
      {R"(reference.path=[{"type": "arc", "radius": 0, "angle": 1}])", "reference.path[0].radius"},
      {R"(reference.path={"type": "arc"})", "reference.path"},
  };
  for (const auto& [set, path] : bad) {
    try {
      LoadScenario(Experiment("paper.json"), {set});
      ADD_FAILURE() << set << " was accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.json_path(), path) << set << ": " << e.what();
    }
  }
}

Eigen::Vector2d Leader(const TrialResult& r, int t) { return r.vessels[0].pose[t].head<2>(); }

// Through the two 90-degree turns of paper_turns.json the fault-free fleet
// keeps its slots (the relayed reference follows the path; the slots turn
// with it) without a false alarm, and the leader runs along the path.
TEST(ReferencePathTest, TheFleetKeepsItsSlotsThroughTheTurns) {
  const Scenario s = LoadScenario(Experiment("paper_turns.json"));
  TrialWorkspace workspace;
  const TrialResult r = RunTrial(s, TrialOptions(), &workspace);
  EXPECT_TRUE(r.metrics.success);
  EXPECT_EQ(r.metrics.false_alarms, 0);
  ASSERT_TRUE(r.metrics.converged_step.has_value());
  double peak = 0.0;
  for (int t = *r.metrics.converged_step; t < r.steps_run; ++t) {
    peak = std::max(peak, r.formation_error[t]);
  }
  EXPECT_LT(peak, s.success.tolerance);
  const ReferencePath path({s.reference.start[0], s.reference.start[1]}, s.reference.heading,
                           s.reference.path);
  const double ds = s.reference.speed * s.dt;
  for (int t = 10; t < r.steps_run; ++t) {
    EXPECT_LT((Leader(r, t) - path.Position(ds * t)).norm(), 0.1) << "step " << t;
  }
  // The turns happened: the leader ends heading along +x again, 24 + 20 L up.
  EXPECT_GT(Leader(r, r.steps_run - 1).y(), 8 + 40);
}

// One straight piece longer than the run is the paper's line, up to rounding.
TEST(ReferencePathTest, OneStraightPieceIsThePaperLine) {
  TrialWorkspace workspace;
  const TrialResult a =
      RunTrial(LoadScenario(Experiment("paper_faults.json")), TrialOptions(), &workspace);
  const TrialResult b = RunTrial(
      LoadScenario(Experiment("paper_faults.json"),
                   {R"(reference.path=[{"type": "straight", "length": 1000}])"}),
      TrialOptions(), &workspace);
  ASSERT_EQ(a.formation_error.size(), b.formation_error.size());
  for (size_t t = 0; t < a.formation_error.size(); ++t) {
    EXPECT_NEAR(a.formation_error[t], b.formation_error[t], 1e-9) << "step " << t;
  }
  ASSERT_EQ(a.events.size(), b.events.size());
  for (size_t k = 0; k < a.events.size(); ++k) EXPECT_EQ(a.events[k].step, b.events[k].step);
}

}  // namespace
}  // namespace usvdmpc
