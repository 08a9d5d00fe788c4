// Hand-made scenarios that the metric and score tests share.
#pragma once

#include <initializer_list>
#include <vector>

#include "usvdmpc/agent/events.h"
#include "usvdmpc/model/scenario.h"
#include "usvdmpc/model/vessel_id.h"

namespace usvdmpc {

// 20 steps, tolerance 0.1, hold 3, settle_within 5, recover_within 4, and a
// bias on 2->4 active in A = [10, 12): W = [10, 16), |W| = 6.
inline Scenario TwentyStepsWithOneFault() {
  Scenario s;
  s.steps = 20;
  s.success.settle_within = 5;
  s.success.recover_within = 4;
  FaultConfig f;
  f.type = FaultType::kBias;
  f.link = {2, 4};
  f.start = 10;
  f.end = 12;
  f.magnitude = 1.0;
  s.faults.push_back(f);
  return s;
}

// An error series of n steps: E = 0.01 everywhere but a converging start
// (2.0, 0.5) and the steps in `out`, which are at `level`.
inline std::vector<double> Series(std::initializer_list<int> out, double level = 0.5, int n = 20) {
  std::vector<double> e(n, 0.01);
  e[0] = 2.0;
  e[1] = 0.5;
  for (int t : out) e[t] = level;
  return e;
}

// A declaration of the link sender -> receiver given by SPEC ids (1-based,
// as the faults' links above); a Declaration holds 0-based indices.
inline Declaration Declared(int step, int sender, int receiver) {
  return {step, VesselIndex(sender), VesselIndex(receiver)};
}

}  // namespace usvdmpc
