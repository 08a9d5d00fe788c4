#include "usvdmpc/mc/statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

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

FixedPointSum::FixedPointSum(double unit) : unit_(unit) {
  if (!(std::isfinite(unit) && unit > 0.0)) {
    throw std::invalid_argument("FixedPointSum unit: must be finite and > 0, got " +
                                std::to_string(unit));
  }
}

void FixedPointSum::Add(double value) {
  if (!(value > 0.0)) return;  // NaN, negative and zero add nothing
  // A sample beyond 10^36 units (10^21 L, 10^33 µs) saturates there: the
  // conversion stays defined and 10^2 such samples still fit.
  const double units = std::min(std::nearbyint(value / unit_), 1e36);
  units_ += static_cast<Int128>(units);
}

double FixedPointSum::value() const { return static_cast<double>(units_) * unit_; }

std::string FixedPointSum::ToString() const {
  if (units_ == 0) return "0";
  Int128 v = units_;
  const bool negative = v < 0;
  std::string digits;
  while (v != 0) {
    const int d = static_cast<int>(v % 10);
    digits.push_back(static_cast<char>('0' + (negative ? -d : d)));
    v /= 10;
  }
  if (negative) digits.push_back('-');
  return std::string(digits.rbegin(), digits.rend());
}

bool FixedPointSum::FromString(const std::string& text) {
  if (text.empty() || text.size() > 39) return false;
  Int128 v = 0;
  for (char c : text) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + (c - '0');
  }
  if (v < 0) return false;  // wrapped
  units_ = v;
  return true;
}

namespace {

// The overflow bucket's index: the zero bucket, the logarithmic ones, then it.
int OverflowBucket(const LogScale& s) {
  return static_cast<int>(std::ceil(std::log(s.max / s.min) / std::log(s.ratio))) + 1;
}

const LogScale& Validated(const LogScale& s) {
  s.Validate();
  return s;
}

}  // namespace

void LogScale::Validate() const {
  const auto fail = [](const char* field, const std::string& range, double value) {
    throw std::invalid_argument(std::string("LogScale.") + field + ": must be " + range +
                                ", got " + std::to_string(value));
  };
  if (!(std::isfinite(max) && max > 0.0)) fail("max", "finite and > 0", max);
  if (!(min > 0.0 && min < max)) fail("min", "in (0, max)", min);
  if (!(std::isfinite(ratio) && ratio > 1.0)) fail("ratio", "finite and > 1", ratio);
  if (!(std::isfinite(sum_unit) && sum_unit > 0.0)) fail("sum_unit", "finite and > 0", sum_unit);
  // In double, so that a scale too fine for an int is refused too.
  const double buckets = std::ceil(std::log(max / min) / std::log(ratio)) + 2;
  if (!(buckets <= kMaxBuckets)) {
    fail("ratio", "large enough for at most " + std::to_string(kMaxBuckets) +
                      " buckets from min to max", ratio);
  }
}

LogHistogram::LogHistogram(const LogScale& scale)
    : scale_(Validated(scale)),
      log_ratio_(std::log(scale.ratio)),
      overflow_bucket_(OverflowBucket(scale)),
      sum_(scale.sum_unit) {}

int LogHistogram::BucketOf(double value) const {
  if (!(value >= scale_.min)) return 0;
  if (value >= scale_.max) return overflow_bucket_;
  // log base ratio of value / min, plus one for the zero bucket.
  const int index = static_cast<int>(std::floor(std::log(value / scale_.min) / log_ratio_)) + 1;
  return std::clamp(index, 1, overflow_bucket_ - 1);
}

double LogHistogram::Representative(int bucket) const {
  double value;
  if (bucket == 0) {
    value = min_;
  } else if (bucket == overflow_bucket_) {
    value = max_;
  } else {
    // Geometric midpoint of [min·r^(b-1), min·r^b).
    value = scale_.min * std::exp(log_ratio_ * (static_cast<double>(bucket) - 0.5));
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
  sum_.Add(value);
}

void LogHistogram::Merge(const LogHistogram& other) {
  if (other.scale_.min != scale_.min || other.scale_.max != scale_.max ||
      other.scale_.ratio != scale_.ratio || other.scale_.sum_unit != scale_.sum_unit) {
    throw std::invalid_argument("LogHistogram::Merge: different scales");
  }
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
  sum_.Merge(other.sum_);
}

bool LogHistogram::Restore(int first,
                           std::vector<uint64_t> counts,
                           const std::string& sum,
                           double min,
                           double max) {
  long long total = 0;
  for (uint64_t c : counts) {
    if (c > static_cast<uint64_t>(std::numeric_limits<long long>::max() - total)) return false;
    total += static_cast<long long>(c);
  }
  if (first < 0 || first + static_cast<long long>(counts.size()) > overflow_bucket_ + 1) {
    return false;
  }
  FixedPointSum restored(scale_.sum_unit);
  if (!restored.FromString(sum)) return false;
  if (total > 0 && !(std::isfinite(min) && std::isfinite(max) && 0.0 <= min && min <= max)) {
    return false;
  }
  if (total == 0 && !counts.empty()) counts.clear();
  counts_ = std::move(counts);
  first_bucket_ = total > 0 ? first : 0;
  count_ = total;
  sum_ = restored;
  min_ = total > 0 ? min : 0.0;
  max_ = total > 0 ? max : 0.0;
  return true;
}

double LogHistogram::mean() const {
  if (count_ == 0) return std::numeric_limits<double>::quiet_NaN();
  return sum_.value() / static_cast<double>(count_);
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

namespace {

// Type-7 percentile from an order-statistic function over `count` samples.
template <typename Order>
double InterpolatedPercentile(long long count, double q, Order order) {
  if (count == 0) return std::numeric_limits<double>::quiet_NaN();
  q = std::clamp(q, 0.0, 1.0);
  const double position = q * static_cast<double>(count - 1);
  const long long lo = static_cast<long long>(std::floor(position));
  const long long hi = std::min(lo + 1, count - 1);
  const double a = order(lo);
  const double b = hi == lo ? a : order(hi);
  return a + (position - static_cast<double>(lo)) * (b - a);
}

}  // namespace

double LogHistogram::Percentile(double q) const {
  return InterpolatedPercentile(count_, q, [this](long long r) { return OrderStatistic(r); });
}

void IntHistogram::Add(long long value) {
  value = std::max(value, 0LL);
  if (value >= kLimit) {
    ++overflow_;
  } else {
    if (static_cast<size_t>(value) >= counts_.size()) counts_.resize(value + 1, 0);
    ++counts_[static_cast<size_t>(value)];
  }
  min_ = count_ == 0 ? value : std::min(min_, value);
  max_ = count_ == 0 ? value : std::max(max_, value);
  ++count_;
  sum_ += value;
}

void IntHistogram::Merge(const IntHistogram& other) {
  if (other.count_ == 0) return;
  if (count_ == 0) {
    *this = other;
    return;
  }
  if (other.counts_.size() > counts_.size()) counts_.resize(other.counts_.size(), 0);
  for (size_t v = 0; v < other.counts_.size(); ++v) counts_[v] += other.counts_[v];
  overflow_ += other.overflow_;
  min_ = std::min(min_, other.min_);
  max_ = std::max(max_, other.max_);
  count_ += other.count_;
  sum_ += other.sum_;
}

double IntHistogram::mean() const {
  return count_ == 0 ? std::numeric_limits<double>::quiet_NaN()
                     : static_cast<double>(sum_) / static_cast<double>(count_);
}

double IntHistogram::OrderStatistic(long long rank) const {
  long long seen = 0;
  for (size_t v = 0; v < counts_.size(); ++v) {
    seen += static_cast<long long>(counts_[v]);
    if (rank < seen) return static_cast<double>(v);
  }
  return static_cast<double>(max_);
}

double IntHistogram::Percentile(double q) const {
  return InterpolatedPercentile(count_, q, [this](long long r) { return OrderStatistic(r); });
}

std::vector<std::array<long long, 2>> IntHistogram::Buckets() const {
  std::vector<std::array<long long, 2>> out;
  for (size_t v = 0; v < counts_.size(); ++v) {
    if (counts_[v] > 0) out.push_back({static_cast<long long>(v), static_cast<long long>(counts_[v])});
  }
  if (overflow_ > 0) out.push_back({kLimit, static_cast<long long>(overflow_)});
  return out;
}

bool IntHistogram::Restore(const std::vector<std::array<long long, 2>>& buckets,
                           long long sum,
                           long long min,
                           long long max) {
  IntHistogram h;
  long long previous = -1;
  for (const auto& [value, count] : buckets) {
    if (value <= previous || value < 0 || value > kLimit || count <= 0) return false;
    previous = value;
    if (value == kLimit) {
      h.overflow_ = static_cast<uint64_t>(count);
    } else {
      h.counts_.resize(static_cast<size_t>(value) + 1, 0);
      h.counts_[static_cast<size_t>(value)] = static_cast<uint64_t>(count);
    }
    h.count_ += count;
  }
  if (h.count_ > 0 && !(0 <= min && min <= max && sum >= 0)) return false;
  h.sum_ = h.count_ > 0 ? sum : 0;
  h.min_ = h.count_ > 0 ? min : 0;
  h.max_ = h.count_ > 0 ? max : 0;
  *this = std::move(h);
  return true;
}

}  // namespace usvdmpc
