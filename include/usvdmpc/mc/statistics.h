// Statistics for Monte Carlo summaries (SPEC §13): binomial confidence
// intervals and the mergeable histograms every summary percentile comes from.
//
// Why histograms rather than samples: a sweep of 10^7 trials makes ~6·10^9
// solves; a histogram costs O(buckets) per cell whatever the number of
// trials, and merging two is an exact integer addition (counts, and sums kept
// in fixed point), so per-thread, per-shard and per-rank histograms give the
// same summary in any order. A summary's percentiles are always taken from
// its histograms, so a merged summary equals one run by construction.
#pragma once

#include <array>
#include <cstdint>
#include <string>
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

// A sum of non-negative samples in fixed point: each sample is rounded to a
// multiple of `unit` and the multiples are added as 128-bit integers, so the
// sum does not depend on the order of additions or merges. 2^127 units hold
// 10^14 samples of 10^9 at a unit of 10^-15; a sample is capped at 10^36
// units.
class FixedPointSum {
 public:
  // Throws std::invalid_argument unless unit is finite and > 0.
  explicit FixedPointSum(double unit);
  void Add(double value);
  void Merge(const FixedPointSum& other) { units_ += other.units_; }
  double value() const;
  double unit() const { return unit_; }
  // Exact decimal text of the integer count of units, and back.
  std::string ToString() const;
  // False when `text` is not a decimal integer within range.
  bool FromString(const std::string& text);
  bool operator==(const FixedPointSum& o) const { return units_ == o.units_ && unit_ == o.unit_; }

 private:
  __extension__ using Int128 = __int128;
  double unit_;
  Int128 units_ = 0;
};

// The bins of a LogHistogram: a zero bucket [0, min), logarithmic buckets of
// relative width ratio - 1 from min to max, and an overflow bucket [max, inf).
struct LogScale {
  double min;
  double max;
  double ratio;
  double sum_unit;  // fixed-point unit of the sum

  // The most buckets a scale may have: a state (accumulator.h) holds one
  // histogram's buckets as a list, and its reader refuses longer spans.
  static constexpr int kMaxBuckets = 100000;
  // Throws std::invalid_argument naming the field and its range: min in
  // (0, max), max finite, ratio finite and > 1, sum_unit finite and > 0,
  // at most kMaxBuckets buckets.
  void Validate() const;
};
// Solve and batch times, µs: 1 ns to 1000 s, 1% buckets, sums in ns.
inline constexpr LogScale kMicrosecondScale{1e-3, 1e9, 1.01, 1e-3};
// Formation errors, L (or m): 10^-15 (the paper's E reaches 10^-8 and below)
// to 10^9, 1% buckets, sums in units of 10^-15.
inline constexpr LogScale kLengthScale{1e-15, 1e9, 1.01, 1e-15};

// Histogram of non-negative samples on a LogScale, with the exact count,
// fixed-point sum, min and max. Percentiles use the definition of metrics.h
// Percentile (linear interpolation between order statistics, numpy's
// default) with each order statistic replaced by its bucket's geometric
// midpoint (the zero bucket by the smallest sample, the overflow bucket by
// the largest), clamped to [min, max]: within sqrt(ratio) - 1 ≈ 0.5% of the
// exact percentile for samples inside [min, max) of the scale.
class LogHistogram {
 public:
  // Throws std::invalid_argument for an invalid scale (LogScale::Validate).
  explicit LogHistogram(const LogScale& scale = kMicrosecondScale);

  // Non-finite samples are not added (callers count them apart); negative
  // ones are added as 0.
  void Add(double value);
  // Requires the same scale (std::invalid_argument otherwise).
  void Merge(const LogHistogram& other);

  const LogScale& scale() const { return scale_; }
  long long count() const { return count_; }
  double mean() const;  // NaN when empty
  double min() const;   // NaN when empty
  double max() const;   // NaN when empty
  double Percentile(double q) const;  // NaN when empty; q in [0, 1]

  // The buckets, for serialisation: bucket b's count is counts()[b - first()].
  int first() const { return first_bucket_; }
  const std::vector<uint64_t>& counts() const { return counts_; }
  const FixedPointSum& sum() const { return sum_; }
  int bucket_count() const { return overflow_bucket_ + 1; }
  // Rebuilds a histogram from its parts; false if they are inconsistent.
  bool Restore(int first,
               std::vector<uint64_t> counts,
               const std::string& sum,
               double min,
               double max);

 private:
  int BucketOf(double value) const;
  double Representative(int bucket) const;
  double OrderStatistic(long long rank) const;

  LogScale scale_;
  double log_ratio_;
  int overflow_bucket_;
  // counts_[i] is the count of bucket first_bucket_ + i.
  std::vector<uint64_t> counts_;
  int first_bucket_ = 0;
  long long count_ = 0;
  FixedPointSum sum_;
  double min_ = 0.0, max_ = 0.0;
};

// Histogram of non-negative integers (steps: delays, recovery steps, steps
// out of band): one bucket per value below kLimit and an overflow bucket,
// with the exact count, sum, min and max. Percentiles are exact (the same
// definition as metrics.h) unless they fall in the overflow bucket, which
// stands for the largest sample.
class IntHistogram {
 public:
  static constexpr int kLimit = 1 << 20;  // above the step cap

  void Add(long long value);
  void Merge(const IntHistogram& other);

  long long count() const { return count_; }
  double mean() const;  // NaN when empty
  double Percentile(double q) const;
  long long max() const { return max_; }  // 0 when empty
  long long min() const { return min_; }  // 0 when empty

  // Non-zero buckets as (value, count), ascending; the overflow bucket has
  // value kLimit.
  std::vector<std::array<long long, 2>> Buckets() const;
  long long sum() const { return sum_; }
  bool Restore(const std::vector<std::array<long long, 2>>& buckets,
               long long sum,
               long long min,
               long long max);

 private:
  double OrderStatistic(long long rank) const;

  std::vector<uint64_t> counts_;  // counts_[v], v < kLimit; grown on demand
  uint64_t overflow_ = 0;
  long long count_ = 0, sum_ = 0, min_ = 0, max_ = 0;
};

}  // namespace usvdmpc
