#include "usvdmpc/mc/statistics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "usvdmpc/sim/metrics.h"

namespace usvdmpc {
namespace {

// Expected values by the formula, z = 1.959963984540054, z^2 = 3.841458820694124:
//   d = 1 + z^2/n,  c = (p + z^2/2n) / d,  h = z/d · sqrt(p(1-p)/n + z^2/4n^2).
TEST(WilsonIntervalTest, KnownValues) {
  // 0/10: p = 0, d = 1.3841459, c = h = 0.19207294/1.3841459 = 0.1387664,
  // so [0, 2c] = [0, 0.2775328].
  auto ci = WilsonInterval(0, 10);
  EXPECT_EQ(ci[0], 0.0);
  EXPECT_NEAR(ci[1], 0.2775327999, 1e-9);

  // 5/10: c = 0.5, h = 1.959964/1.3841459 · sqrt(0.025 + 0.0096036) = 0.2634069.
  ci = WilsonInterval(5, 10);
  EXPECT_NEAR(ci[0], 0.2365930905, 1e-9);
  EXPECT_NEAR(ci[1], 0.7634069095, 1e-9);

  // 10/10 mirrors 0/10: [1 - 0.2775328, 1].
  ci = WilsonInterval(10, 10);
  EXPECT_NEAR(ci[0], 0.7224672001, 1e-9);
  EXPECT_EQ(ci[1], 1.0);

  // 81/263: p = 0.3079848, d = 1.0146063, c = 0.3107490, h = 0.0554605.
  ci = WilsonInterval(81, 263);
  EXPECT_NEAR(ci[0], 0.2552885199, 1e-9);
  EXPECT_NEAR(ci[1], 0.3662095770, 1e-9);

  // 0/1: [0, z^2/(1+z^2)] = [0, 0.7934507].
  ci = WilsonInterval(0, 1);
  EXPECT_EQ(ci[0], 0.0);
  EXPECT_NEAR(ci[1], 0.7934506856, 1e-9);
}

TEST(WilsonIntervalTest, UndefinedWithoutTrials) {
  const auto ci = WilsonInterval(0, 0);
  EXPECT_TRUE(std::isnan(ci[0]));
  EXPECT_TRUE(std::isnan(ci[1]));
}

TEST(WilsonIntervalTest, ContainsTheEstimateAndNarrowsWithN) {
  double previous_width = 1.0;
  for (long long n : {10, 100, 1000, 10000}) {
    const auto ci = WilsonInterval(3 * n / 10, n);
    EXPECT_LE(ci[0], 0.3);
    EXPECT_GE(ci[1], 0.3);
    EXPECT_LT(ci[1] - ci[0], previous_width);
    previous_width = ci[1] - ci[0];
  }
}

// Percentiles of the histogram against the exact ones (metrics.h Percentile,
// the same type-7 definition) on skewed, solve-time-like samples.
TEST(LogHistogramTest, PercentilesWithinTwoPercentOfExact) {
  std::mt19937_64 generator(42);
  // Log-normal around 800 µs with a heavy right tail, plus a few fast
  // outliers well below it.
  std::lognormal_distribution<double> solve_us(std::log(800.0), 0.6);
  for (int n : {1, 2, 7, 100, 5000}) {
    std::vector<double> samples;
    LogHistogram histogram;
    for (int i = 0; i < n; ++i) {
      const double x = i % 97 == 5 ? 3.0 : solve_us(generator);
      samples.push_back(x);
      histogram.Add(x);
    }
    ASSERT_EQ(histogram.count(), n);
    for (double q : {0.0, 0.01, 0.25, 0.5, 0.9, 0.95, 0.99, 1.0}) {
      const double exact = Percentile(samples, q);
      EXPECT_NEAR(histogram.Percentile(q), exact, 0.02 * exact) << "n=" << n << " q=" << q;
      // The bucket width promises much better than the 2% asked for.
      EXPECT_NEAR(histogram.Percentile(q), exact, 0.0051 * exact) << "n=" << n << " q=" << q;
    }
    const SampleSummary exact = Summarize(samples);
    EXPECT_NEAR(histogram.mean(), exact.mean, 1e-6 * exact.mean + 1e-3);
    EXPECT_EQ(histogram.max(), exact.max);
  }
}

TEST(LogHistogramTest, MergeEqualsAddingEverything) {
  std::mt19937_64 generator(7);
  std::exponential_distribution<double> solve_us(1.0 / 500.0);
  LogHistogram all, a, b, c;
  for (int i = 0; i < 3000; ++i) {
    const double x = solve_us(generator);
    all.Add(x);
    (i % 3 == 0 ? a : i % 3 == 1 ? b : c).Add(x);
  }
  // Two merge orders: counts are integers, so both give the same answer.
  LogHistogram abc = a, cba = c;
  abc.Merge(b);
  abc.Merge(c);
  cba.Merge(b);
  cba.Merge(a);
  for (const LogHistogram* h : {&abc, &cba}) {
    EXPECT_EQ(h->count(), all.count());
    EXPECT_EQ(h->mean(), all.mean());
    EXPECT_EQ(h->max(), all.max());
    EXPECT_EQ(h->min(), all.min());
    for (double q : {0.5, 0.95, 0.99}) EXPECT_EQ(h->Percentile(q), all.Percentile(q));
  }
}

TEST(LogHistogramTest, EmptyAndZeroSamples) {
  LogHistogram empty;
  EXPECT_EQ(empty.count(), 0);
  EXPECT_TRUE(std::isnan(empty.Percentile(0.5)));
  EXPECT_TRUE(std::isnan(empty.mean()));

  LogHistogram zeros;
  zeros.Add(0.0);
  zeros.Add(0.0);
  zeros.Add(std::nan(""));  // ignored
  EXPECT_EQ(zeros.count(), 2);
  EXPECT_EQ(zeros.Percentile(0.5), 0.0);
  EXPECT_EQ(zeros.max(), 0.0);
}

}  // namespace
}  // namespace usvdmpc
