#include "bench_support.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <map>
#include <memory>
#include <utility>

#include "usvdmpc/io/scenario_io.h"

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

size_t UpperSettledFrom(int np) {
  // UpperBenchInstances: the followers' problems, step by step.
  const RecordedProblems& r = Recorded(np);
  return static_cast<size_t>(kStartupSteps) * static_cast<size_t>(r.num_vessels - 1);
}

size_t LowerSettledFrom(int np) {
  // Solve order: the same number of lower problems at every step.
  const RecordedProblems& r = Recorded(np);
  return r.steps > 0 ? static_cast<size_t>(kStartupSteps) * (r.lower.size() /
                                                              static_cast<size_t>(r.steps))
                     : 0;
}

}  // namespace usvdmpc::bench

// Counting allocator: the executable interposes malloc, calloc and realloc
// and forwards them to the allocator whose free() the process uses: glibc's
// __libc_* functions, or with jemalloc linked (CMakeLists.txt) its
// non-standard API. The counter is a plain thread_local (initial-exec TLS in
// the executable: no allocation to make it). Not under AddressSanitizer,
// which interposes malloc itself.
#if defined(USVDMPC_BENCH_JEMALLOC)
#include <jemalloc/jemalloc.h>

#include <limits>
#include <new>
#endif
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
namespace {
thread_local uint64_t tls_allocations = 0;
}  // namespace

extern "C" {
#if defined(USVDMPC_BENCH_JEMALLOC)
// mallocx and rallocx leave size 0 undefined: it is one byte here, as
// malloc(0) returns a unique pointer; realloc(p, 0) frees p.
void* malloc(size_t size) {
  ++tls_allocations;
  return mallocx(size == 0 ? 1 : size, 0);
}
void* calloc(size_t count, size_t size) {
  ++tls_allocations;
  if (size != 0 && count > std::numeric_limits<size_t>::max() / size) return nullptr;
  const size_t bytes = count * size;
  return mallocx(bytes == 0 ? 1 : bytes, MALLOCX_ZERO);
}
void* realloc(void* ptr, size_t size) {
  ++tls_allocations;
  if (ptr == nullptr) return mallocx(size == 0 ? 1 : size, 0);
  if (size == 0) {
    dallocx(ptr, 0);
    return nullptr;
  }
  return rallocx(ptr, size, 0);
}
}  // extern "C"

// jemalloc also replaces operator new and delete (libjemalloc's C++ part),
// which would bypass the counter: the same calls, counted. The aligned
// forms stay jemalloc's own (uncounted, as glibc's aligned_alloc is).
void* operator new(std::size_t size) {
  void* p = malloc(size);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* operator new[](std::size_t size) { return ::operator new(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept { return malloc(size); }
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept { return malloc(size); }
void operator delete(void* p) noexcept {
  if (p != nullptr) dallocx(p, 0);
}
void operator delete[](void* p) noexcept { ::operator delete(p); }
void operator delete(void* p, std::size_t size) noexcept {
  if (p != nullptr) sdallocx(p, size == 0 ? 1 : size, 0);
}
void operator delete[](void* p, std::size_t size) noexcept { ::operator delete(p, size); }
void operator delete(void* p, const std::nothrow_t&) noexcept { ::operator delete(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { ::operator delete(p); }

extern "C" {
#else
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
#endif
}  // extern "C"

uint64_t usvdmpc::bench::ThreadAllocationCount() { return tls_allocations; }
#else
uint64_t usvdmpc::bench::ThreadAllocationCount() { return 0; }
#endif
