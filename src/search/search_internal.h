// What the parts of the worst-case search share (search_spec.cc: the search
// file and its box; search_run.cc: the optimiser and random search;
// search_output.cc: the result, history and trials line). Internal to the
// usvdmpc_search target.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "usvdmpc/mc/sweep.h"

namespace usvdmpc::internal {

// A box key the search never turns into a coordinate: a choice or edges
// draw, whose values are the arms.
bool IsChoice(const DrawSpec& d);

// The value of a non-choice box key (uniform, uniform_int) at u in [0, 1];
// uniform_int keys split [0, 1] into hi - lo + 1 equal cells.
nlohmann::json ValueAt(const DrawSpec& d, double u);

}  // namespace usvdmpc::internal

namespace usvdmpc {

// NLopt's version, "2.7.1" (the search's `meta.nlopt_version`).
std::string NloptVersion();

}  // namespace usvdmpc
