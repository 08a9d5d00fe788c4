#include "bench_support.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <map>
#include <memory>
#include <utility>

#include "usvdmpc/scenario_io.h"

namespace usvdmpc::bench {

namespace {

// Fixed seed of the neighbour synthesis: the instance set never changes.
constexpr uint64_t kInstanceSeed = 20230104;

}  // namespace

const Scenario& PaperScenario() {
  static const Scenario scenario = LoadScenario(USVDMPC_BENCH_SCENARIO);
  return scenario;
}

const RecordedProblems& Recorded(int np) {
  static std::map<int, std::unique_ptr<RecordedProblems>> cache;
  std::unique_ptr<RecordedProblems>& slot = cache[np];
  if (!slot) slot = std::make_unique<RecordedProblems>(RecordProblems(PaperScenario(), np));
  return *slot;
}

const std::vector<UpperLayerProblem>& UpperInstances(int np, int neighbours) {
  static std::map<std::pair<int, int>, std::vector<UpperLayerProblem>> cache;
  const auto key = std::make_pair(np, neighbours);
  auto it = cache.find(key);
  if (it == cache.end()) {
    it = cache.emplace(key, UpperBenchInstances(Recorded(np), neighbours, kInstanceSeed)).first;
  }
  return it->second;
}

const std::vector<LowerLayerProblem>& LowerInstances(int np) { return Recorded(np).lower; }

}  // namespace usvdmpc::bench

// Counting allocator: glibc lets a program interpose malloc and forward to
// __libc_malloc, which the matching free() accepts. The counter is a plain
// thread_local (initial-exec TLS in the executable: no allocation to make it).
// Not under AddressSanitizer, which interposes malloc itself.
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
namespace {
thread_local uint64_t tls_allocations = 0;
}  // namespace

extern "C" {
void* __libc_malloc(size_t size);
void* __libc_calloc(size_t count, size_t size);
void* __libc_realloc(void* ptr, size_t size);

void* malloc(size_t size) {
  ++tls_allocations;
  return __libc_malloc(size);
}
void* calloc(size_t count, size_t size) {
  ++tls_allocations;
  return __libc_calloc(count, size);
}
void* realloc(void* ptr, size_t size) {
  ++tls_allocations;
  return __libc_realloc(ptr, size);
}
}  // extern "C"

uint64_t usvdmpc::bench::ThreadAllocationCount() { return tls_allocations; }
#else
uint64_t usvdmpc::bench::ThreadAllocationCount() { return 0; }
#endif
