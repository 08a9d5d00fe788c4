#include "usvdmpc/agent/detector.h"

#include <algorithm>
#include <vector>

namespace usvdmpc {

namespace {

// The paper's test (SPEC §8.2): declare when r >= sigma.
class ThresholdDetector final : public Detector {
 public:
  explicit ThresholdDetector(double sigma) : sigma_(sigma) {}
  bool Observe(double r) override {
    last_ = r;
    return r >= sigma_;
  }
  double statistic() const override { return last_; }

 private:
  double sigma_;
  double last_ = 0.0;
};

// One-sided CUSUM (SPEC §8.3): g(t) = max(0, g(t-1) + r(t) - nu), g = 0
// before the link's first residual; declare when g >= h. A residual that
// stays below the drift nu keeps g at 0; one of nu + s for k steps brings g
// to k s, so a ramp of slope s per step (residual about s once each shift is
// accepted) is declared after about h / (s - nu) steps.
class CusumDetector final : public Detector {
 public:
  explicit CusumDetector(const CusumConfig& c) : drift_(c.drift), threshold_(c.threshold) {}
  bool Observe(double r) override {
    g_ = std::max(0.0, g_ + r - drift_);
    return g_ >= threshold_;
  }
  double statistic() const override { return g_; }

 private:
  double drift_, threshold_;
  double g_ = 0.0;
};

// Chi-square-type window (SPEC §8.3): the sum of r^2 over the link's last W
// residuals (fewer while the link has had fewer) >= c. The sum is formed
// afresh from the ring each time (W is small), so it does not drift by
// rounding over a long trial.
class WindowDetector final : public Detector {
 public:
  explicit WindowDetector(const WindowConfig& c)
      : threshold_(c.threshold), ring_(static_cast<size_t>(c.length), 0.0) {}
  bool Observe(double r) override {
    ring_[next_] = r * r;
    next_ = (next_ + 1) % ring_.size();
    sum_ = 0.0;
    for (double x : ring_) sum_ += x;
    return sum_ >= threshold_;
  }
  double statistic() const override { return sum_; }

 private:
  double threshold_;
  std::vector<double> ring_;  // r^2 of the last W residuals, 0 before the first
  size_t next_ = 0;
  double sum_ = 0.0;
};

// How each detector of USVDMPC_DETECTORS (model/scenario.h) is made, in the
// list's order: the one place a detector's class is named.
struct DetectorFactory {
  DetectorKind kind;
  std::unique_ptr<Detector> (*make)(const PvConfig& pv);
};
constexpr DetectorFactory kFactories[] = {
    {DetectorKind::kThreshold,
     [](const PvConfig& pv) -> std::unique_ptr<Detector> {
       return std::make_unique<ThresholdDetector>(pv.sigma);
     }},
    {DetectorKind::kCusum,
     [](const PvConfig& pv) -> std::unique_ptr<Detector> {
       return std::make_unique<CusumDetector>(pv.cusum);
     }},
    {DetectorKind::kWindow,
     [](const PvConfig& pv) -> std::unique_ptr<Detector> {
       return std::make_unique<WindowDetector>(pv.window);
     }},
};
static_assert(std::size(kFactories) == kDetectorCount,
              "a detector of USVDMPC_DETECTORS without its factory (or one too many)");
static_assert(
    [] {
      for (size_t i = 0; i < kDetectorCount; ++i) {
        if (kFactories[i].kind != kDetectorDescriptors[i].kind) return false;
      }
      return true;
    }(),
    "kFactories is not in the order of USVDMPC_DETECTORS");

}  // namespace

std::unique_ptr<Detector> MakeDetector(const PvConfig& pv) {
  return kFactories[static_cast<size_t>(DescriptorOf(pv.detector).kind)].make(pv);
}

}  // namespace usvdmpc
