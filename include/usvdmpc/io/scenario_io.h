// Scenario files (SPEC §15): loading, strict validation, overrides by path,
// and the resolved JSON form. Every error is an InputError naming the file and
// the JSON path (e.g. "faults[0].link").
//
// The entry point for a scenario's user: it includes what loading one needs,
// the scenario's limits, its paths, and the strict JSON reading, errors and
// atomic writes of base/ that the tool's readers and writers share.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "usvdmpc/base/errors.h"
#include "usvdmpc/base/files.h"
#include "usvdmpc/base/json.h"
#include "usvdmpc/io/scenario_limits.h"
#include "usvdmpc/io/scenario_paths.h"
#include "usvdmpc/model/scenario.h"

namespace usvdmpc {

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

// Loads a scenario file and applies overrides in order.
Scenario LoadScenario(const std::string& file, const std::vector<std::string>& sets = {});

}  // namespace usvdmpc
