// Scenario files (SPEC §15): loading, strict validation, overrides by path,
// and the resolved JSON form. Every error is an InputError naming the file and
// the JSON path (e.g. "faults[0].link").
#pragma once

#include <array>
#include <functional>
#include <ostream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "usvdmpc/scenario.h"

namespace usvdmpc {

// Bad input: the CLI maps it to exit status 2.
class InputError : public std::runtime_error {
 public:
  InputError(std::string file, std::string json_path, const std::string& message);
  const std::string& file() const { return file_; }
  const std::string& json_path() const { return json_path_; }
  const std::string& message() const { return message_; }

 private:
  std::string file_, json_path_, message_;
};

// The scenario document with every default of SPEC §15 (integrator_dt,
// lower.np and lower.nc are null: derived). It doubles as the schema that
// paths are checked against.
const nlohmann::json& ScenarioDefaults();

// Reads and parses a JSON file; a missing file or malformed JSON is an
// InputError (the path is "" for a whole-document problem).
nlohmann::json ReadJsonFile(const std::string& file);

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
// taken as a bare string otherwise ("algorithm=decentralized").
std::pair<std::string, nlohmann::json> ParseSetArgument(const std::string& arg);

// Loads a scenario file and applies overrides in order.
Scenario LoadScenario(const std::string& file, const std::vector<std::string>& sets = {});

// Checks output files before any work (SPEC §14): each must be "-" (standard
// output, where allowed) or a path whose folder exists and is writable, that
// is not a directory, a device or any other existing non-regular file, not
// the same file (device and inode, or the same path) as any input, and not
// the same as another output. Throws InputError naming the output.
void CheckOutputFiles(const std::vector<std::string>& outputs,
                      const std::vector<std::string>& inputs);

// Writes a JSON document atomically: a temporary file beside the target, then
// rename. On failure nothing is left behind and std::runtime_error is thrown.
void WriteJsonAtomically(const std::string& file, const nlohmann::json& doc, int indent = 1);

// The same for any content: `write` streams it into the temporary file; an
// exception from it, a failed stream or a failed rename leaves nothing behind.
void WriteFileAtomically(const std::string& file,
                         const std::function<void(std::ostream&)>& write);

}  // namespace usvdmpc
