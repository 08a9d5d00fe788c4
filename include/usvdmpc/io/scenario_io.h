// Scenario files (SPEC §15): loading, strict validation, overrides by path,
// and the resolved JSON form. Every error is an InputError naming the file and
// the JSON path (e.g. "faults[0].link"). InputError, strict JSON reading and
// atomic writes are base/'s (errors.h, json.h, files.h), included here.
#pragma once

#include <array>
#include <functional>
#include <cstddef>
#include <ostream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "usvdmpc/base/errors.h"
#include "usvdmpc/base/files.h"
#include "usvdmpc/base/json.h"
#include "usvdmpc/layers/limits.h"
#include "usvdmpc/model/scenario.h"

namespace usvdmpc {

// Limits of a scenario: ranges a user means, so that a mistyped file is bad
// input, named with its cap, rather than hours of work or gigabytes of
// output. 50 vessels with N_p 20 and N_c 19 are well inside them.
inline constexpr int kMaxSteps = 10'000;
inline constexpr int kMaxVessels = 64;
// kMaxHorizon and kMaxControlHorizon (N_p, N_c): layers/limits.h.
inline constexpr int kMaxLowerSubsteps = 100;
inline constexpr int kMaxFaults = 1'000;
inline constexpr int kMaxPathPieces = 1'000;
inline constexpr int kMaxDetectorWindow = 1'000;
inline constexpr int kMaxLatency = 1'000;  // network.latency, in steps
// RK4 steps of the plant per lower-layer period (integrator_dt >=
// dt / lower.substeps / this) and per trial, over every vessel.
inline constexpr double kMaxIntegratorSubsteps = 100'000;
inline constexpr double kMaxTrialIntegratorSteps = 1e9;
// The layer solves' work per trial, in units of one residual's derivative
// with respect to one input of a solve (about a microsecond each on one
// core, or less): steps x vessels x (N_p N_c^2 + lower.substeps x m x
// N_p,lower N_c,lower^2), m the lower layer's RK4 steps per prediction step.
// 1e10 is a trial of a few hours.
inline constexpr double kMaxTrialWork = 1e10;

// The scenario document with every default of SPEC §15 (integrator_dt,
// lower.np and lower.nc are null: derived). It doubles as the schema that
// paths are checked against.
const nlohmann::json& ScenarioDefaults();

// Validates a scenario document (every key optional, unknown keys rejected,
// types and ranges checked, topology connectivity and fault targets checked)
// and builds the Scenario. `source` names the file in errors.
Scenario ScenarioFromJson(const nlohmann::json& doc, const std::string& source);

// The normal topology's links [sender, receiver] of a scenario document, as
// the scenario would resolve them (listed, default or generated from its
// formation), without validating the rest of it. Throws InputError when the
// formation or topology is invalid.
std::vector<std::array<int, 2>> ResolvedEdges(const nlohmann::json& doc, const std::string& source);

// What a valid scenario asks that its vessel cannot do, as one line each:
// a reference speed above the preset's steady speed at full thrust or above
// the upper layer's surge bound.
std::vector<std::string> ScenarioWarnings(const Scenario& scenario);

// The resolved scenario as a complete document (every key present).
nlohmann::json ScenarioToJson(const Scenario& scenario);

// True when `path` ("pv.sigma", "faults[0].start", "initial.poses[2][1]")
// names a location allowed by the schema; otherwise fills *why.
bool IsValidScenarioPath(const std::string& path, std::string* why);

// Writes `value` at `path` into a scenario document, creating the objects and
// array elements on the way (a new faults[k] starts as an empty object).
// Throws InputError naming `source` and the path when the path is not valid.
void SetScenarioPath(nlohmann::json* doc,
                     const std::string& path,
                     const nlohmann::json& value,
                     const std::string& source);

// Splits a command-line override "PATH=VALUE". VALUE is parsed as JSON when it
// parses (numbers, true/false/null, lists, objects, quoted strings) and is
// taken as a bare string otherwise ("algorithm=decentralized"). An argument
// that is not valid UTF-8, a number out of double's range and a value nested
// deeper than kMaxJsonDepth (base/json.h) are InputErrors.
std::pair<std::string, nlohmann::json> ParseSetArgument(const std::string& arg);

// Loads a scenario file and applies overrides in order.
Scenario LoadScenario(const std::string& file, const std::vector<std::string>& sets = {});

}  // namespace usvdmpc
