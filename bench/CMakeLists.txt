# usvdmpc_bench: one Google Benchmark binary for both layers, the reference
# solvers, the fleet step, the trial and the sweep throughput (bench/README.md).
add_executable(usvdmpc_bench
  bench_support.cc
  layer_benchmarks.cc
  fleet_benchmarks.cc)
target_link_libraries(usvdmpc_bench PRIVATE
  usvdmpc::usvdmpc usvdmpc_testing benchmark::benchmark OpenMP::OpenMP_CXX)
target_compile_options(usvdmpc_bench PRIVATE ${USVDMPC_WARNINGS})
# The benchmarks time with the library's internal clock (src/base/clock.h).
target_include_directories(usvdmpc_bench PRIVATE ${PROJECT_SOURCE_DIR}/src)
if(USVDMPC_JEMALLOC_FOUND)
  # The allocation counter (bench_support.cc) forwards to jemalloc.
  target_link_libraries(usvdmpc_bench PRIVATE ${USVDMPC_JEMALLOC_LIBRARY})
  target_include_directories(usvdmpc_bench PRIVATE ${USVDMPC_JEMALLOC_INCLUDE_DIR})
  target_compile_definitions(usvdmpc_bench PRIVATE USVDMPC_BENCH_JEMALLOC=1)
endif()
# The instances are recorded from the shipped paper fault scenario, found by
# absolute path so that the binary runs from any directory.
target_compile_definitions(usvdmpc_bench PRIVATE
  USVDMPC_BENCH_SCENARIO="${PROJECT_SOURCE_DIR}/experiments/paper_faults.json")
set_target_properties(usvdmpc_bench PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# usvdmpc_multistart_study: the upper layer's multi-start measurement of
# issue 12 (bench/README.md); run by hand, not by ctest.
add_executable(usvdmpc_multistart_study multistart_study.cc)
target_link_libraries(usvdmpc_multistart_study PRIVATE usvdmpc::usvdmpc usvdmpc_testing)
target_compile_options(usvdmpc_multistart_study PRIVATE ${USVDMPC_WARNINGS})
target_include_directories(usvdmpc_multistart_study PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(usvdmpc_multistart_study PRIVATE
  USVDMPC_BENCH_SCENARIO="${PROJECT_SOURCE_DIR}/experiments/paper_faults.json")
set_target_properties(usvdmpc_multistart_study PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
