// The layers check their options before building anything (layer_types.h,
// IsValid): a horizon, bound or weight out of range is a
// std::invalid_argument whose message names the field and its range, never a
// crash (before the check, UpperLayerSolver with N_c = 25 built the N_c = 20
// cost function beside 75 bounds and segfaulted).
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "layers/layer_common.h"
#include "layers/upper_residuals.h"
#include "usvdmpc/layers/limits.h"
#include "usvdmpc/layers/lower_layer.h"
#include "usvdmpc/layers/reference_solver.h"
#include "usvdmpc/layers/upper_layer.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {
namespace {

::testing::AssertionResult Contains(const std::string& text, const std::string& part) {
  if (text.find(part) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "\"" << text << "\" lacks \"" << part << "\"";
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// The message of the std::invalid_argument that `construct` throws ("" if it
// throws nothing; any other exception fails the test).
std::string Refusal(const std::function<void()>& construct) {
  try {
    construct();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

std::string UpperRefusal(const UpperLayerOptions& o) {
  return Refusal([&] { UpperLayerSolver solver{o}; });
}

UpperLayerOptions Upper(int np, int nc) {
  UpperLayerOptions o;
  o.np = np;
  o.nc = nc;
  return o;
}

TEST(LayerOptionsTest, AnUpperControlHorizonOutOfRangeIsRefusedByName) {
  for (int nc : {0, 21, 25, -1}) {
    const std::string message = UpperRefusal(Upper(30, nc));
    EXPECT_TRUE(Contains(message, "UpperLayerOptions.nc = " + std::to_string(nc) + ": "));
    EXPECT_TRUE(Contains(message, "1..20 (kMaxControlHorizon)"));
    std::string error;
    EXPECT_FALSE(Upper(30, nc).IsValid(&error));
    EXPECT_EQ(error, message);
    EXPECT_FALSE(Upper(30, nc).IsValid(nullptr));
  }
  // N_c longer than N_p: move blocking has nothing to block.
  EXPECT_TRUE(Contains(UpperRefusal(Upper(5, 8)), "UpperLayerOptions.nc = 8: "));
  EXPECT_TRUE(Contains(UpperRefusal(Upper(5, 8)), "<= np (5)"));
}

TEST(LayerOptionsTest, AnUpperPredictionHorizonOutOfRangeIsRefusedByName) {
  EXPECT_TRUE(Contains(UpperRefusal(Upper(0, 4)), "UpperLayerOptions.np = 0: must be in 1..30"));
  EXPECT_TRUE(Contains(UpperRefusal(Upper(0, 0)), "UpperLayerOptions.np = 0"));
  EXPECT_TRUE(Contains(UpperRefusal(Upper(kMaxHorizon + 1, 4)),
                       "UpperLayerOptions.np = 31: must be in 1..30 (kMaxHorizon)"));
}

TEST(LayerOptionsTest, TheLimitsThemselvesAndTheDefaultsConstruct) {
  for (const UpperLayerOptions& o :
       {UpperLayerOptions(), Upper(kMaxHorizon, kMaxControlHorizon), Upper(1, 1), Upper(20, 20)}) {
    std::string error = "untouched";
    EXPECT_TRUE(o.IsValid(&error)) << error;
    EXPECT_EQ(error, "untouched");
    EXPECT_EQ(UpperRefusal(o), "") << o.np << " " << o.nc;
  }
  UpperLayerOptions reference = Upper(kMaxHorizon, kMaxControlHorizon);
  reference.solver = SolverBackend::kReference;
  EXPECT_EQ(UpperRefusal(reference), "");
  // A box of one point per coordinate is a box (Ceres holds them fixed).
  UpperLayerOptions point;
  point.input_min = point.input_max = Eigen::Vector3d(1.0, 0.0, 0.0);
  EXPECT_EQ(UpperRefusal(point), "");
}

TEST(LayerOptionsTest, BadUpperBoundsAreRefusedByName) {
  UpperLayerOptions crossed;
  crossed.input_min.y() = 3.0;  // above input_max.y() = 2
  EXPECT_TRUE(Contains(UpperRefusal(crossed),
                       "UpperLayerOptions.input_min[1] = 3: must be <= input_max[1] (2)"));
  UpperLayerOptions nan;
  nan.input_max.z() = kNaN;
  EXPECT_TRUE(Contains(UpperRefusal(nan), "UpperLayerOptions.input_max[2] = nan: must be finite"));
  UpperLayerOptions unbounded;
  unbounded.input_min.x() = -kInf;
  EXPECT_TRUE(Contains(UpperRefusal(unbounded), "UpperLayerOptions.input_min[0] = -inf"));
}

TEST(LayerOptionsTest, BadUpperWeightsAreRefusedByName) {
  const std::vector<std::pair<Eigen::Vector3d UpperLayerOptions::*, std::string>> weights = {
      {&UpperLayerOptions::Q, "Q"},
      {&UpperLayerOptions::R, "R"},
      {&UpperLayerOptions::F, "F"},
      {&UpperLayerOptions::G, "G"},
      {&UpperLayerOptions::terminal, "terminal"},
      {&UpperLayerOptions::rate, "rate"}};
  for (const auto& [field, name] : weights) {
    for (double bad : {-1.0, kNaN, kInf}) {
      UpperLayerOptions o;
      (o.*field)[1] = bad;
      EXPECT_TRUE(Contains(UpperRefusal(o), "UpperLayerOptions." + name + "[1] = "));
      EXPECT_TRUE(Contains(UpperRefusal(o), "must be finite and >= 0"));
    }
  }
  UpperLayerOptions zero;
  zero.F.setZero();  // a term switched off is a valid weight
  EXPECT_EQ(UpperRefusal(zero), "");
}

TEST(LayerOptionsTest, TheUpperStepAndStoppingRulesAreChecked) {
  UpperLayerOptions o;
  o.dt_s = 0.0;
  EXPECT_TRUE(Contains(UpperRefusal(o), "UpperLayerOptions.dt_s = 0: must be finite and > 0"));
  o = UpperLayerOptions();
  o.function_tolerance = -1e-8;
  EXPECT_TRUE(Contains(UpperRefusal(o), "UpperLayerOptions.function_tolerance"));
  o = UpperLayerOptions();
  o.max_iterations = -1;
  EXPECT_TRUE(Contains(UpperRefusal(o), "UpperLayerOptions.max_iterations = -1: must be >= 0"));
  o = UpperLayerOptions();
  o.solver = static_cast<SolverBackend>(7);
  EXPECT_TRUE(Contains(UpperRefusal(o), "UpperLayerOptions.solver = 7"));
}

LowerLayerOptions Lower(int np, int nc) {
  LowerLayerOptions o;
  o.np = np;
  o.nc = nc;
  return o;
}

TEST(LayerOptionsTest, TheLowerLayerChecksItsOptionsAndItsModel) {
  const VesselModel model = MakeVesselModel("paper");
  const auto refusal = [&](const LowerLayerOptions& o) {
    return Refusal([&] { LowerLayerSolver solver{model, o}; });
  };
  EXPECT_EQ(refusal(LowerLayerOptions()), "");
  EXPECT_EQ(refusal(Lower(kMaxHorizon, kMaxControlHorizon)), "");
  for (int nc : {0, 21, 25, -1}) {
    EXPECT_TRUE(Contains(refusal(Lower(30, nc)),
                         "LowerLayerOptions.nc = " + std::to_string(nc) + ": must be in 1..20"));
  }
  EXPECT_TRUE(Contains(refusal(Lower(3, 4)), "LowerLayerOptions.nc = 4"));
  EXPECT_TRUE(Contains(refusal(Lower(0, 1)), "LowerLayerOptions.np = 0"));
  LowerLayerOptions o;
  o.prediction_substeps = 0;
  EXPECT_TRUE(Contains(refusal(o), "LowerLayerOptions.prediction_substeps = 0: must be >= 1"));
  o = LowerLayerOptions();
  o.input_min[1] = 2.0;
  EXPECT_TRUE(Contains(refusal(o), "LowerLayerOptions.input_min[1] = 2: must be <= input_max[1]"));
  o = LowerLayerOptions();
  o.R[0] = -0.5;
  EXPECT_TRUE(Contains(refusal(o), "LowerLayerOptions.R[0] = -0.5: must be finite and >= 0"));
  o = LowerLayerOptions();
  o.Q[2] = kNaN;
  EXPECT_TRUE(Contains(refusal(o), "LowerLayerOptions.Q[2] = nan"));
  // A model whose Finalize() was never called has no M^-1 to predict with.
  EXPECT_TRUE(Contains(Refusal([] {
                         LowerLayerSolver solver{VesselModel(), LowerLayerOptions()};
                       }),
                       "VesselModel.M_inv"));
}

TEST(LayerOptionsTest, TheReferenceSolversCheckTheirOptionsAndSettings) {
  EXPECT_TRUE(Contains(Refusal([] { UpperReferenceSolver solver{Upper(30, 25)}; }),
                       "UpperLayerOptions.nc = 25"));
  EXPECT_TRUE(Contains(Refusal([] { UpperReferenceSolver solver{Upper(0, 0)}; }),
                       "UpperLayerOptions.np = 0"));
  ReferenceSolverSettings settings;
  settings.max_iterations = -1;
  EXPECT_TRUE(Contains(Refusal([&] {
                         UpperReferenceSolver solver{UpperLayerOptions(), settings};
                       }),
                       "ReferenceSolverSettings.max_iterations = -1"));
  settings = ReferenceSolverSettings();
  settings.projected_gradient_tolerance = kNaN;
  EXPECT_TRUE(Contains(Refusal([&] {
                         UpperReferenceSolver solver{UpperLayerOptions(), settings};
                       }),
                       "ReferenceSolverSettings.projected_gradient_tolerance"));
  EXPECT_EQ(Refusal([] { UpperReferenceSolver solver{UpperLayerOptions()}; }), "");

  const VesselModel model = MakeVesselModel("paper");
  EXPECT_TRUE(Contains(Refusal([&] {
                         LowerReferenceSolver solver{model, Lower(4, 5)};
                       }),
                       "LowerLayerOptions.nc = 5"));
  LowerLayerOptions substeps;
  substeps.prediction_substeps = 2;
  EXPECT_TRUE(Contains(Refusal([&] {
                         LowerReferenceSolver solver{model, substeps};
                       }),
                       "LowerLayerOptions.prediction_substeps = 2: must be 1"));
  EXPECT_TRUE(Contains(Refusal([] {
                         LowerReferenceSolver solver{VesselModel(), LowerLayerOptions()};
                       }),
                       "VesselModel.M_inv"));
  EXPECT_EQ(Refusal([&] { LowerReferenceSolver solver{model, LowerLayerOptions()}; }), "");
}

// The last guard, for the internal entry points that take options unchecked:
// no N_c outside 1..kMaxControlHorizon gets a cost function of another size.
TEST(LayerOptionsTest, TheCostFunctionDispatchRefusesAControlHorizonOutOfRange) {
  const auto size_of = [](int nc) {
    return internal::DispatchControlHorizon(nc, []<int NC>() { return NC; });
  };
  EXPECT_EQ(size_of(1), 1);
  EXPECT_EQ(size_of(kMaxControlHorizon), kMaxControlHorizon);
  for (int nc : {0, -1, kMaxControlHorizon + 1, 25}) {
    EXPECT_THROW(size_of(nc), std::invalid_argument) << nc;
  }
  static_assert(3 * kMaxControlHorizon <= internal::BoxedProblem::kMaxVariables);
}

}  // namespace
}  // namespace usvdmpc
