// Noisy sensing (sensing.h, SPEC §15 `sensing`): std and bias 0 change
// nothing, bit for bit; a bias is exactly what the controllers see on top
// of the truth, and the metrics keep the truth; the noise has the std asked
// for, comes from the trial's streams (same seed, same noise) and reaches
// the lower layer's velocity too.
#include <cmath>
#include <functional>
#include <vector>

#include <gtest/gtest.h>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/sensing.h"
#include "usvdmpc/sim/simulation.h"
#include "support/function_hooks.h"

namespace usvdmpc {
namespace {

Scenario Paper(int steps, const nlohmann::json& sensing = nullptr) {
  nlohmann::json doc{{"steps", steps}};
  if (!sensing.is_null()) doc["sensing"] = sensing;
  return ScenarioFromJson(doc, "test");
}

// The pose z0 every upper-layer problem starts from: z0[t][i].
struct UpperStarts {
  std::vector<std::vector<Eigen::Vector3d>> z0;
  FunctionHooks hooks;
  UpperStarts() {
    hooks.upper = [this](int i, int t, const UpperLayerProblem& p) {
      if (static_cast<int>(z0.size()) <= t) z0.resize(t + 1, std::vector<Eigen::Vector3d>(6));
      z0[t][i] = p.z0;
    };
  }
};

TEST(SensingTest, ZeroStdAndBiasAreBitIdenticalToNoSensingKey) {
  const Scenario exact = Paper(30);
  const Scenario zero = Paper(30, {{"pose_std", {0, 0, 0}},
                                   {"pose_bias", {0, 0, 0}},
                                   {"velocity_std", {0, 0, 0}},
                                   {"velocity_bias", {0, 0, 0}}});
  TrialWorkspace ws;
  TrialOptions options;
  options.seed = 7;
  const TrialResult a = RunTrial(exact, options, &ws);
  const TrialResult b = RunTrial(zero, options, &ws);
  EXPECT_EQ(a.formation_error, b.formation_error);
  ASSERT_EQ(a.vessels.size(), b.vessels.size());
  for (size_t i = 0; i < a.vessels.size(); ++i) {
    EXPECT_EQ(a.vessels[i].pose, b.vessels[i].pose) << i;
    EXPECT_EQ(a.vessels[i].upper_input, b.vessels[i].upper_input) << i;
  }
  // A std of 1e-6 is seen: the noise is not ignored.
  const TrialResult c = RunTrial(Paper(30, {{"pose_std", {1e-6, 1e-6, 0}}}), options, &ws);
  EXPECT_NE(a.formation_error, c.formation_error);
}

TEST(SensingTest, TheControllersSeeTheBiasAndTheMetricsTheTruth) {
  // Every vessel believes itself 0.3 L ahead in x: each steers its truth
  // 0.3 L behind its slot, so the true formation error settles at 0.3.
  const Scenario biased = Paper(40, {{"pose_bias", {0.3, 0, 0}}});
  UpperStarts starts;
  TrialOptions options;
  options.hooks = &starts.hooks;
  TrialWorkspace ws;
  const TrialResult r = RunTrial(biased, options, &ws);
  ASSERT_EQ(starts.z0.size(), 40u);
  for (int t : {0, 1, 20, 39}) {
    for (int i = 0; i < 6; ++i) {
      const Eigen::Vector3d seen = starts.z0[t][i] - r.vessels[i].pose[t];
      EXPECT_NEAR(seen.x(), 0.3, 1e-12) << t << " " << i;
      EXPECT_NEAR(seen.y(), 0.0, 1e-12);
      EXPECT_NEAR(seen.z(), 0.0, 1e-12);
    }
  }
  EXPECT_NEAR(r.formation_error.back(), 0.3, 0.02);
  const TrialResult exact = RunTrial(Paper(40), TrialOptions{}, &ws);
  EXPECT_LT(exact.formation_error.back(), 0.01);
}

TEST(SensingTest, NoiseHasItsStdAndComesFromTheTrialsStream) {
  const Scenario noisy = Paper(50, {{"pose_std", {0.05, 0.02, 0.01}}});
  UpperStarts starts;
  TrialOptions options;
  options.seed = 11;
  options.trial_index = 3;
  options.hooks = &starts.hooks;
  TrialWorkspace ws;
  const TrialResult r = RunTrial(noisy, options, &ws);
  std::array<double, 3> sum{0, 0, 0}, sum2{0, 0, 0};
  int count = 0;
  for (int t = 0; t < 50; ++t) {
    for (int i = 0; i < 6; ++i) {
      const Eigen::Vector3d e = starts.z0[t][i] - r.vessels[i].pose[t];
      for (int k = 0; k < 3; ++k) {
        sum[k] += e[k];
        sum2[k] += e[k] * e[k];
      }
      ++count;
    }
  }
  const std::array<double, 3> expected{0.05, 0.02, 0.01};
  for (int k = 0; k < 3; ++k) {
    const double mean = sum[k] / count;
    const double std_dev = std::sqrt(sum2[k] / count - mean * mean);
    // 300 draws: the sample std is within 4% (1 sigma) of the true one.
    EXPECT_NEAR(std_dev, expected[k], 0.15 * expected[k]) << k;
    EXPECT_NEAR(mean, 0.0, 4.0 * expected[k] / std::sqrt(count)) << k;
  }
  // The same (seed, trial) draws the same noise; another trial other noise.
  UpperStarts again;
  options.hooks = &again.hooks;
  RunTrial(noisy, options, &ws);
  EXPECT_EQ(starts.z0, again.z0);
  UpperStarts other;
  options.hooks = &other.hooks;
  options.trial_index = 4;
  RunTrial(noisy, options, &ws);
  EXPECT_NE(starts.z0[10], other.z0[10]);
}

TEST(SensingTest, VelocityNoiseReachesBothLayersAndLeavesThePoseAlone) {
  SensingConfig config;
  config.velocity_std = {0.1, 0.1, 0.1};
  config.velocity_bias = {1.0, 0.0, 0.0};
  const Sensing sensing(config, 5, 2);
  const Eigen::Vector3d truth(0.5, 0.0, 0.1);
  EXPECT_EQ(sensing.Pose(0, 3, truth), truth);  // exact pose: the truth itself
  const Eigen::Vector3d upper = sensing.Velocity(0, 3, truth);
  const Eigen::Vector3d lower0 = sensing.LowerVelocity(0, 3, 0, truth);
  const Eigen::Vector3d lower1 = sensing.LowerVelocity(0, 3, 1, truth);
  EXPECT_NE(upper, truth);
  EXPECT_NE(lower0, lower1);  // each lower period measures afresh
  EXPECT_EQ(lower0, sensing.LowerVelocity(0, 3, 0, truth));
  EXPECT_NE(lower0, sensing.LowerVelocity(1, 3, 0, truth));
  // The bias: 1 on u, within 6 std of it.
  EXPECT_NEAR(upper.x() - truth.x(), 1.0, 0.6);
  // Pose noise does not move when velocities become noisy.
  SensingConfig both = config;
  both.pose_std = {0.1, 0.1, 0.1};
  SensingConfig pose_only;
  pose_only.pose_std = {0.1, 0.1, 0.1};
  EXPECT_EQ(Sensing(both, 5, 2).Pose(0, 3, truth), Sensing(pose_only, 5, 2).Pose(0, 3, truth));
}

TEST(SensingTest, TheDynamicPlantsLowerLayerMeasuresNoisyVelocities) {
  const nlohmann::json doc{{"steps", 4}, {"plant", "dynamic"},
                           {"sensing", {{"velocity_std", {0.05, 0.05, 0.05}}}}};
  const Scenario s = ScenarioFromJson(doc, "test");
  std::vector<Eigen::Vector3d> nu0;
  FunctionHooks observer;
  observer.lower = [&](int i, int, const LowerLayerProblem& p) {
    if (i == 2) nu0.push_back(p.nu0);
  };
  TrialOptions options;
  options.hooks = &observer;
  TrialWorkspace ws;
  const TrialResult r = RunTrial(s, options, &ws);
  ASSERT_EQ(nu0.size(), 4u);
  // At step 0 the hull moves at the uniform initial velocity (1, 0, 0).
  EXPECT_NE(nu0[0], Eigen::Vector3d(1.0, 0.0, 0.0));
  EXPECT_NEAR((nu0[0] - Eigen::Vector3d(1.0, 0.0, 0.0)).norm(), 0.0, 0.5);
  EXPECT_EQ(r.vessels[2].lower_output[0], Eigen::Vector3d(1.0, 0.0, 0.0));
}

}  // namespace
}  // namespace usvdmpc
