#include "usvdmpc/detector.h"

namespace usvdmpc {

namespace {

// The paper's test: declare when r >= sigma.
class ThresholdDetector final : public Detector {
 public:
  explicit ThresholdDetector(double sigma) : sigma_(sigma) {}
  bool Observe(double residual) override {
    last_ = residual;
    return residual >= sigma_;
  }
  double statistic() const override { return last_; }

 private:
  double sigma_;
  double last_ = 0.0;
};

}  // namespace

std::unique_ptr<Detector> MakeDetector(const PvConfig& pv) {
  switch (pv.detector) {
    case DetectorKind::kThreshold:
      break;
  }
  return std::make_unique<ThresholdDetector>(pv.sigma);
}

}  // namespace usvdmpc
