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

bool IsHelp(const std::string& arg) { return arg == "-h" || arg == "--help"; }

}  // namespace usvdmpc::cli
