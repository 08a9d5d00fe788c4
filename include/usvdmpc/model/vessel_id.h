// Vessel ids and vessel indices: which side counts from 1.
//
// SPEC numbers vessels 1..N, the leader 1, in every file and output: a
// scenario's `faults[].link` and `faults[].agent`, `network.links[].link`,
// `topology.edges` and `vessels[].ids`, and the run document's `events[]`,
// `residuals[].sender` and vessel `id`. The Scenario (scenario.h) keeps these
// values as they were read, 1-based.
//
// Everything that runs a trial speaks 0-based vessel indices, the leader 0:
// the network (net/network.h), the topology (net/topology.h), the vessel
// controllers (agent/vessel_controller.h), the events and declarations
// (agent/events.h), the simulation's records (sim/simulation.h) and the links
// the metrics match declarations against (sim/metrics.h). The one exception
// is the closest pair of sim/metrics.h (PairSeparation, SeparationMetrics):
// it is a value of the trial-metrics document, read back from trial lines,
// so it holds the document's 1-based ids. A 1-based id is
// turned into an index where the Scenario is read by these (the network's
// channels, the fault links, the metrics' corrupted links) and back where a
// record is written (io/run_output.cc), with the two functions below, so that
// a search for them finds every edge.
#pragma once

namespace usvdmpc {

// The 0-based index of the vessel SPEC calls `id` (1-based).
constexpr int VesselIndex(int id) { return id - 1; }

// The 1-based SPEC id of the vessel at 0-based `index`.
constexpr int VesselId(int index) { return index + 1; }

}  // namespace usvdmpc
