#include "usvdmpc/statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace usvdmpc {

std::array<double, 2> WilsonInterval(long long successes, long long n, double z) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (n <= 0 || successes < 0 || successes > n) return {nan, nan};
  const double nn = static_cast<double>(n);
  const double p = static_cast<double>(successes) / nn;
  const double z2 = z * z;
  const double denominator = 1.0 + z2 / nn;
  const double center = (p + z2 / (2.0 * nn)) / denominator;
  const double half = z / denominator * std::sqrt(p * (1.0 - p) / nn + z2 / (4.0 * nn * nn));
  // At x = 0 and x = n the bound is exactly 0 or 1 analytically (c = h);
  // pin it rather than report a rounding residue such as -1e-17.
  const double lo = successes == 0 ? 0.0 : std::max(0.0, center - half);
  const double hi = successes == n ? 1.0 : std::min(1.0, center + half);
  return {lo, hi};
}

int LogHistogram::BucketOf(double value) {
  if (!(value >= kMin)) return 0;
  // log base kRatio of value / kMin, plus one for the underflow bucket.
  const double index = std::floor(std::log(value / kMin) / std::log(kRatio));
  // 2^30 buckets reach 10^(4.3·10^6) µs: far past any double; the cap only
  // keeps the conversion defined for +inf.
  return static_cast<int>(std::min(index, 1073741823.0)) + 1;
}

double LogHistogram::Representative(int bucket) const {
  double value;
  if (bucket == 0) {
    value = min_;
  } else {
    // Geometric midpoint of [kMin·r^(b-1), kMin·r^b).
    value = kMin * std::pow(kRatio, static_cast<double>(bucket) - 0.5);
  }
  return std::clamp(value, min_, max_);
}

void LogHistogram::Add(double value) {
  if (!std::isfinite(value)) return;
  value = std::max(value, 0.0);
  const int bucket = BucketOf(value);
  if (counts_.empty()) {
    first_bucket_ = bucket;
    counts_.assign(1, 0);
  } else if (bucket < first_bucket_) {
    counts_.insert(counts_.begin(), static_cast<size_t>(first_bucket_ - bucket), 0);
    first_bucket_ = bucket;
  } else if (bucket >= first_bucket_ + static_cast<int>(counts_.size())) {
    counts_.resize(static_cast<size_t>(bucket - first_bucket_) + 1, 0);
  }
  ++counts_[static_cast<size_t>(bucket - first_bucket_)];
  min_ = count_ == 0 ? value : std::min(min_, value);
  max_ = count_ == 0 ? value : std::max(max_, value);
  ++count_;
  sum_ns_ += std::llround(value * 1e3);
}

void LogHistogram::Merge(const LogHistogram& other) {
  if (other.count_ == 0) return;
  if (count_ == 0) {
    *this = other;
    return;
  }
  const int first = std::min(first_bucket_, other.first_bucket_);
  const int end = std::max(first_bucket_ + static_cast<int>(counts_.size()),
                           other.first_bucket_ + static_cast<int>(other.counts_.size()));
  std::vector<uint64_t> merged(static_cast<size_t>(end - first), 0);
  for (size_t i = 0; i < counts_.size(); ++i) {
    merged[static_cast<size_t>(first_bucket_ - first) + i] += counts_[i];
  }
  for (size_t i = 0; i < other.counts_.size(); ++i) {
    merged[static_cast<size_t>(other.first_bucket_ - first) + i] += other.counts_[i];
  }
  counts_ = std::move(merged);
  first_bucket_ = first;
  min_ = std::min(min_, other.min_);
  max_ = std::max(max_, other.max_);
  count_ += other.count_;
  sum_ns_ += other.sum_ns_;
}

double LogHistogram::mean() const {
  if (count_ == 0) return std::numeric_limits<double>::quiet_NaN();
  return static_cast<double>(sum_ns_) * 1e-3 / static_cast<double>(count_);
}

double LogHistogram::min() const {
  return count_ == 0 ? std::numeric_limits<double>::quiet_NaN() : min_;
}

double LogHistogram::max() const {
  return count_ == 0 ? std::numeric_limits<double>::quiet_NaN() : max_;
}

double LogHistogram::OrderStatistic(long long rank) const {
  // The extremes are known exactly.
  if (rank <= 0) return min_;
  if (rank >= count_ - 1) return max_;
  long long seen = 0;
  for (size_t i = 0; i < counts_.size(); ++i) {
    seen += static_cast<long long>(counts_[i]);
    if (rank < seen) return Representative(first_bucket_ + static_cast<int>(i));
  }
  return max_;
}

double LogHistogram::Percentile(double q) const {
  if (count_ == 0) return std::numeric_limits<double>::quiet_NaN();
  q = std::clamp(q, 0.0, 1.0);
  const double position = q * static_cast<double>(count_ - 1);
  const long long lo = static_cast<long long>(std::floor(position));
  const long long hi = std::min(lo + 1, count_ - 1);
  const double a = OrderStatistic(lo);
  const double b = hi == lo ? a : OrderStatistic(hi);
  return a + (position - static_cast<double>(lo)) * (b - a);
}

}  // namespace usvdmpc
