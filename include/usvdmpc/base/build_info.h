// Build provenance, reported in every summary's `meta`.
#pragma once

#include <string>

namespace usvdmpc {

const char* ProjectVersion();
const char* GitCommit();
const char* BuildType();
const char* CompilerId();
std::string CeresVersion();
// The malloc the running process uses: "jemalloc" (the CLI links it when it
// is found at configure time) or "glibc". Timing figures depend on it.
const char* AllocatorName();
std::string EigenVersion();

}  // namespace usvdmpc
