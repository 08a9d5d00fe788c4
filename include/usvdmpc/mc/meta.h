// The `meta` block of the documents a sweep, a merge and a search write
// (usvdmpc.summary/2, usvdmpc.search/1): provenance, not results. One
// function writes its common part, so that the documents cannot drift apart.
#pragma once

#include <nlohmann/json.hpp>

namespace usvdmpc {

// The build (version, git_commit, compiler, build_type, ceres_version,
// eigen_version, and the allocator that timed the trials) and the run
// (threads, wall_seconds — null when not finite — and seed). `threads` and
// `seed` are JSON because a merged summary has no thread count of its own
// and takes its seed from the shards. Each document adds its own keys on top:
// a sweep its trial counts, hash and shard, the search nlopt_version.
nlohmann::json MetaJson(const nlohmann::json& threads,
                        double wall_seconds,
                        const nlohmann::json& seed);

}  // namespace usvdmpc
