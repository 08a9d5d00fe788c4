#include "common.h"

namespace usvdmpc::cli {

std::string FlagValue(const std::vector<std::string>& args, size_t* i) {
  if (*i + 1 >= args.size()) throw UsageError(args[*i] + " needs a value");
  return args[++*i];
}

long long PositiveFlag(const std::string& flag, const std::string& v) {
  try {
    size_t used = 0;
    if (v.empty() || v[0] == '-' || v[0] == '+') throw std::invalid_argument(v);
    const long long n = std::stoll(v, &used);
    if (used != v.size() || n < 1) throw std::invalid_argument(v);
    return n;
  } catch (const std::exception&) {
    throw UsageError(flag + " takes a positive integer, not '" + v + "'");
  }
}

uint64_t SeedFlag(const std::string& v) {
  try {
    size_t used = 0;
    // stoull would take "-1" as 2^64 - 1.
    if (v.empty() || v[0] < '0' || v[0] > '9') throw std::invalid_argument(v);
    const uint64_t seed = std::stoull(v, &used);
    if (used != v.size()) throw std::invalid_argument(v);
    return seed;
  } catch (const std::exception&) {
    throw UsageError("--seed takes a non-negative integer below 2^64, not '" + v + "'");
  }
}

int ThreadsFlag(const std::string& v) {
  const long long threads = PositiveFlag("--threads", v);
  if (threads > 1024) throw UsageError("--threads is at most 1024");
  return static_cast<int>(threads);
}

bool IsHelp(const std::string& arg) { return arg == "-h" || arg == "--help"; }

}  // namespace usvdmpc::cli
