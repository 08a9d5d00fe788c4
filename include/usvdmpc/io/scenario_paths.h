// Paths into a scenario document ("pv.sigma", "faults[0].start",
// "initial.poses[2][1]"): the grammar of --set and of sweep axes, checked
// against the schema that ScenarioDefaults() doubles as.
#pragma once

#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "usvdmpc/base/errors.h"

namespace usvdmpc {

// The scenario document with every default of SPEC §15 (integrator_dt,
// lower.np and lower.nc are null: derived). It doubles as the schema that
// paths are checked against.
const nlohmann::json& ScenarioDefaults();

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

}  // namespace usvdmpc
