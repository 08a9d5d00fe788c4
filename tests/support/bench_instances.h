// Benchmark instances: real layer problems recorded from a paper-scenario
// trial. The benchmarks solve exactly the problems the closed loop hands its
// solvers, warm starts included (the shifted previous solution). A tool of
// the benchmarks and tests (library usvdmpc_testing), not of the library
// users link.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "usvdmpc/layers/lower_layer.h"
#include "usvdmpc/model/scenario.h"
#include "usvdmpc/layers/upper_layer.h"
#include "usvdmpc/model/vessel.h"

namespace usvdmpc {

// The control horizon paired with a prediction horizon in the benchmarks:
// the paper's N_c = N_p - 1 (4 for 5), so that the whole problem (decision
// variables and residuals) grows with N_p; clamped to 1..20.
int BenchControlHorizon(int np);

// Every layer problem of one trial, in the order they were solved.
struct RecordedProblems {
  UpperLayerOptions upper_options;
  LowerLayerOptions lower_options;
  VesselModel model;
  int num_vessels = 0;
  int steps = 0;                            // steps run
  std::vector<Eigen::Vector2d> slot_world;  // R(theta) o_i, i = 0..N-1
  // upper[t * num_vessels + i]: vessel i's problem F_i at step t.
  std::vector<UpperLayerProblem> upper;
  // Lower problems P_i in solve order (lower.substeps per vessel and step).
  std::vector<LowerLayerProblem> lower;
};

// Runs one trial of `scenario` with N_p = np and N_c = BenchControlHorizon(np)
// for both layers (the scenario's own horizon if np <= 0) and records every
// problem as it is handed to its solver.
RecordedProblems RecordProblems(const Scenario& scenario, int np);

// The followers' upper problems (vessels 2..N, every step) with exactly
// `neighbours` neighbour trajectories. Each keeps as many of its own received
// trajectories as it may and, when it needs more, takes those of other
// vessels at the same step (their assumed trajectories z^a(.|t), i.e. what
// they broadcast), with the matching slot offsets; which ones are kept or
// added is drawn from a stream keyed by (seed, vessel, step).
std::vector<UpperLayerProblem> UpperBenchInstances(const RecordedProblems& recorded,
                                                   int neighbours,
                                                   uint64_t seed);

}  // namespace usvdmpc
