// Pieces every command of the CLI shares: usage errors, flag values, exit
// statuses (SPEC §14: 0 success, 2 bad input, 1 internal failure).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace usvdmpc::cli {

constexpr int kExitInternal = 1;
constexpr int kExitBadInput = 2;

// A malformed command line: exit 2 with the command's usage.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// `--help` was asked for: print the command's usage and exit 0.
struct HelpRequested {};

// The value after a flag, or UsageError.
std::string FlagValue(const std::vector<std::string>& args, size_t* i);

// A positive integer flag value (--threads, --trials), or UsageError.
long long PositiveFlag(const std::string& flag, const std::string& value);

// A --seed value: a non-negative integer below 2^64, or UsageError.
uint64_t SeedFlag(const std::string& value);

// A --threads value: 1 ... 1024, or UsageError.
int ThreadsFlag(const std::string& value);

// True for -h and --help.
bool IsHelp(const std::string& arg);

int Run(const std::vector<std::string>& args);
int Sweep(const std::vector<std::string>& args);
int Validate(const std::vector<std::string>& args);
int Merge(const std::vector<std::string>& args);
int Export(const std::vector<std::string>& args);
int Search(const std::vector<std::string>& args);

extern const char* const kRunUsage;
extern const char* const kSweepUsage;
extern const char* const kValidateUsage;
extern const char* const kMergeUsage;
extern const char* const kExportUsage;
extern const char* const kSearchUsage;

}  // namespace usvdmpc::cli
