// Statistics for Monte Carlo summaries (SPEC §13): binomial confidence
// intervals and a mergeable histogram for solve times.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace usvdmpc {

// Two-sided 95% normal quantile, z = Phi^-1(0.975).
inline constexpr double kZ95 = 1.959963984540054;

// Wilson score interval for `successes` out of `n` Bernoulli trials:
//
//   p = x / n,  c = (p + z^2 / 2n) / (1 + z^2 / n),
//   h = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / 4n^2),   [c - h, c + h].
//
// Chosen over the normal (Wald) interval because it stays inside [0, 1] and
// keeps close to its nominal coverage for rates near 0 or 1 and for small n,
// which is where detection and false-alarm rates live. n must be > 0.
std::array<double, 2> WilsonInterval(long long successes, long long n, double z = kZ95);

// Histogram of positive samples (solve times, µs) on logarithmic buckets of
// relative width `kRatio` - 1 = 1%, with the exact count, sum, min and max.
//
// Why a histogram rather than the samples: a sweep of 10^4 trials makes
// ~6·10^6 solves; a histogram costs O(buckets) per cell whatever the number of
// trials, and merging two is an exact integer addition, so per-thread
// histograms give the same counts in any order. Accuracy: a bucket is
// represented by its geometric midpoint, at most sqrt(1.01) - 1 ≈ 0.5% from
// any sample in it, so a percentile is within 0.5% of the exact one (SPEC asks
// for 2%).
//
// The mean is exact up to 1 ns per sample: the sum is kept in integer
// nanoseconds so that it too is independent of the order of merging.
class LogHistogram {
 public:
  // Bucket b >= 1 holds [kMin·kRatio^(b-1), kMin·kRatio^b); bucket 0 holds
  // everything below kMin (and zero).
  static constexpr double kMin = 1e-3;
  static constexpr double kRatio = 1.01;

  void Add(double value);
  void Merge(const LogHistogram& other);

  long long count() const { return count_; }
  double mean() const;  // NaN when empty
  double min() const;   // NaN when empty
  double max() const;   // NaN when empty

  // Percentile with the definition of metrics.h Percentile (linear
  // interpolation between order statistics, numpy's default), each order
  // statistic replaced by its bucket's midpoint and clamped to [min, max].
  // NaN when empty; q in [0, 1].
  double Percentile(double q) const;

 private:
  static int BucketOf(double value);
  double Representative(int bucket) const;
  // Value of the order statistic of 0-based rank `rank`.
  double OrderStatistic(long long rank) const;

  // counts_[i] is the count of bucket first_bucket_ + i.
  std::vector<uint64_t> counts_;
  int first_bucket_ = 0;
  long long count_ = 0;
  int64_t sum_ns_ = 0;
  double min_ = 0.0, max_ = 0.0;
};

}  // namespace usvdmpc
