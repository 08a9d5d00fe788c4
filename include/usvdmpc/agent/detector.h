// Detectors of post-verification (SPEC §8.2, §8.3): the test a receiver runs
// on the residual sequence r_ij(t) of one incoming link. Each link owns its
// detector, and with it the test's state, for the whole trial (switching is
// permanent, so a declared link is never tested again).
#pragma once

#include <memory>

#include "usvdmpc/model/scenario.h"

namespace usvdmpc {

class Detector {
 public:
  virtual ~Detector() = default;
  // Feeds the link's next residual r_ij(t) >= 0; true when the test trips
  // (the link is to be declared failed and this message discarded).
  virtual bool Observe(double residual) = 0;
  // The test statistic after the last Observe (r, g or the window sum).
  virtual double statistic() const = 0;
};

// The detector `pv.detector` names, with its parameters from `pv` (its row of
// the factory table in src/agent/detector.cc).
std::unique_ptr<Detector> MakeDetector(const PvConfig& pv);

}  // namespace usvdmpc
