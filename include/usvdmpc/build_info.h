// Build provenance, reported in every summary's `meta`.
#pragma once

#include <string>

namespace usvdmpc {

const char* ProjectVersion();
const char* GitCommit();
const char* BuildType();
const char* CompilerId();
std::string CeresVersion();
std::string EigenVersion();

}  // namespace usvdmpc
