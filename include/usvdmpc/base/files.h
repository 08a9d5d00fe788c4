// Output files: checked before any work, written atomically, so that a run
// that fails leaves neither a half-written output nor an overwritten input.
#pragma once

#include <functional>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "usvdmpc/base/errors.h"

namespace usvdmpc {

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
