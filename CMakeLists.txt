cmake_minimum_required(VERSION 3.18)
project(usvdmpc VERSION 0.1.0 LANGUAGES CXX)

option(USVDMPC_BUILD_TESTS "Build the GoogleTest suite" ON)
option(USVDMPC_BUILD_BENCHMARKS "Build the Google Benchmark suite" ON)
option(USVDMPC_SANITIZERS "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(USVDMPC_BUILD_FUZZERS "Build the readers' libFuzzer target with clang, when clang is found" ON)
option(USVDMPC_JEMALLOC "Link the CLI and the benchmarks against jemalloc when it is found (never with the sanitizers)" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
include(GNUInstallDirs)

find_package(Ceres 2.0 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.9 REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
# Worst-case search (`usvdmpc search`, the target usvdmpc_search): NLopt's
# derivative-free methods, through its C API, which Debian's libnlopt-dev and
# libnlopt-cxx-dev both export (whichever config CMake finds first). The CLI
# needs it; a program that links only the core library does not.
find_package(NLopt 2.4 REQUIRED CONFIG)
if(TARGET NLopt::nlopt)
  set(USVDMPC_NLOPT_TARGET NLopt::nlopt)
elseif(TARGET NLopt::nlopt_cxx)
  set(USVDMPC_NLOPT_TARGET NLopt::nlopt_cxx)
else()
  message(FATAL_ERROR "NLopt found without an NLopt::nlopt target (install libnlopt-cxx-dev)")
endif()
message(STATUS "usvdmpc: NLopt ${NLopt_VERSION} (${USVDMPC_NLOPT_TARGET})")
# Optional: sweeps over MPI ranks (`usvdmpc sweep --mpi`).
find_package(MPI COMPONENTS CXX)

# The allocator of the CLI and the benchmarks (bench/README.md, "Allocator"):
# jemalloc when found. Ceres allocates 100-250 blocks per layer solve, and
# glibc's malloc and free took 12-15% of a small solve. Off under the
# sanitizers, which replace malloc themselves; the library never links it.
set(USVDMPC_JEMALLOC_FOUND OFF)
if(USVDMPC_JEMALLOC AND NOT USVDMPC_SANITIZERS)
  find_library(USVDMPC_JEMALLOC_LIBRARY NAMES jemalloc)
  find_path(USVDMPC_JEMALLOC_INCLUDE_DIR jemalloc/jemalloc.h)
  if(USVDMPC_JEMALLOC_LIBRARY AND USVDMPC_JEMALLOC_INCLUDE_DIR)
    set(USVDMPC_JEMALLOC_FOUND ON)
    message(STATUS "usvdmpc: jemalloc found (${USVDMPC_JEMALLOC_LIBRARY}): the CLI and benchmarks use it")
  else()
    message(STATUS "usvdmpc: jemalloc not found (libjemalloc-dev): the CLI and benchmarks use glibc's malloc")
  endif()
endif()

set(USVDMPC_WARNINGS -Wall -Wextra -Wpedantic -Wshadow)
if(USVDMPC_SANITIZERS)
  # No recovery: the first finding fails the test that made it.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=all)
endif()

# Build provenance for the summaries' `meta` (SPEC §13).
execute_process(COMMAND git rev-parse --short=12 HEAD
                WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                OUTPUT_VARIABLE USVDMPC_GIT_COMMIT
                OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT USVDMPC_GIT_COMMIT)
  set(USVDMPC_GIT_COMMIT "unknown")
endif()
configure_file(src/base/build_info.cc.in ${CMAKE_CURRENT_BINARY_DIR}/build_info.cc @ONLY)

# The core library usvdmpc::usvdmpc, folder by folder in the order of the
# layers: a folder includes only the folders before it (tests/layering_test.sh).
# The lists are explicit: a moved or added file must be named here.
set(USVDMPC_LAYERS base model layers net agent sim io mc search mpi)
set(USVDMPC_CORE_SOURCES
  src/base/build_info.cc
  ${CMAKE_CURRENT_BINARY_DIR}/build_info.cc
  src/base/errors.cc
  src/base/files.cc
  src/base/json.cc
  src/model/formation.cc
  src/model/path.cc
  src/model/scenario.cc
  src/model/vessel.cc
  src/layers/layer_common.cc
  src/layers/layer_types.cc
  src/layers/lower_layer.cc
  src/layers/reference_lower.cc
  src/layers/reference_upper.cc
  src/layers/upper_layer.cc
  src/net/network.cc
  src/net/topology.cc
  src/agent/detector.cc
  src/agent/events.cc
  src/agent/vessel_controller.cc
  src/sim/metrics.cc
  src/sim/plant.cc
  src/sim/sensing.cc
  src/sim/simulation.cc
  src/sim/trial_checks.cc
  src/io/run_output.cc
  src/io/reader_conditions.cc
  src/io/reader_formation.cc
  src/io/reader_layers.cc
  src/io/reader_network.cc
  src/io/reader_vessels.cc
  src/io/scenario_paths.cc
  src/io/scenario_reader.cc
  src/io/scenario_writer.cc
  src/mc/accumulator.cc
  src/mc/cell_description.cc
  src/mc/evaluator.cc
  src/mc/meta.cc
  src/mc/progress.cc
  src/mc/resume.cc
  src/mc/statistics.cc
  src/mc/summary.cc
  src/mc/sweep.cc
  src/mc/sweep_runner.cc
  src/mc/table_export.cc
  src/mc/trials_file.cc)
add_library(usvdmpc ${USVDMPC_CORE_SOURCES})
add_library(usvdmpc::usvdmpc ALIAS usvdmpc)
target_compile_features(usvdmpc PUBLIC cxx_std_20)
target_include_directories(usvdmpc PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# Internal headers (src/<folder>/*.h) are not installed; the library's own
# sources, the CLI and the tests include them as "<folder>/name.h".
target_include_directories(usvdmpc PRIVATE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/src>)
target_link_libraries(usvdmpc
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE Ceres::ceres OpenMP::OpenMP_CXX)
# Residual jets of the largest layer problems stay on the stack (no heap
# allocation per cost evaluation); see bench/README.md for the measurement.
# The one performance option of the build: off under the sanitizers, whose
# heap checks then see the jets.
if(NOT USVDMPC_SANITIZERS)
  target_compile_definitions(usvdmpc PRIVATE CERES_AUTODIFF_MAX_RESIDUALS_ON_STACK=512)
endif()
target_compile_options(usvdmpc PRIVATE ${USVDMPC_WARNINGS})

# Optional parts beside the core, each its own target: the worst-case search
# (NLopt) and sweeps over MPI ranks (without MPI it reports that it is not
# built with MPI).
add_library(usvdmpc_search src/search/search_output.cc src/search/search_run.cc
  src/search/search_spec.cc)
add_library(usvdmpc::search ALIAS usvdmpc_search)
target_include_directories(usvdmpc_search PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(usvdmpc_search PUBLIC usvdmpc PRIVATE ${USVDMPC_NLOPT_TARGET} OpenMP::OpenMP_CXX)
target_compile_options(usvdmpc_search PRIVATE ${USVDMPC_WARNINGS})

add_library(usvdmpc_mpi src/mpi/sweep_mpi.cc)
add_library(usvdmpc::mpi ALIAS usvdmpc_mpi)
target_include_directories(usvdmpc_mpi PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(usvdmpc_mpi PUBLIC usvdmpc PRIVATE OpenMP::OpenMP_CXX)
target_compile_options(usvdmpc_mpi PRIVATE ${USVDMPC_WARNINGS})
if(MPI_CXX_FOUND)
  target_compile_definitions(usvdmpc_mpi PRIVATE USVDMPC_HAVE_MPI=1)
  target_link_libraries(usvdmpc_mpi PRIVATE MPI::MPI_CXX)
  message(STATUS "usvdmpc: MPI ${MPI_CXX_VERSION} found: sweep --mpi enabled")
else()
  message(STATUS "usvdmpc: MPI not found: sweep --mpi disabled")
endif()

# Tools of the tests and benchmarks (recorded layer instances); not part of
# the library users link.
add_library(usvdmpc_testing STATIC tests/support/bench_instances.cc)
target_include_directories(usvdmpc_testing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tests)
target_link_libraries(usvdmpc_testing PUBLIC usvdmpc::usvdmpc)
target_compile_options(usvdmpc_testing PRIVATE ${USVDMPC_WARNINGS})

add_executable(usvdmpc_cli
  cli/common.cc cli/export.cc cli/main.cc cli/merge.cc cli/run.cc cli/search.cc cli/sweep.cc
  cli/validate.cc)
set_target_properties(usvdmpc_cli PROPERTIES OUTPUT_NAME usvdmpc
                      RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
target_link_libraries(usvdmpc_cli PRIVATE usvdmpc::usvdmpc usvdmpc::search usvdmpc::mpi)
target_include_directories(usvdmpc_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
# The CLI quiets Ceres' logging (glog, a dependency of Ceres::ceres).
if(TARGET glog::glog)
  target_link_libraries(usvdmpc_cli PRIVATE glog::glog)
endif()
target_compile_options(usvdmpc_cli PRIVATE ${USVDMPC_WARNINGS})
if(USVDMPC_JEMALLOC_FOUND)
  target_link_libraries(usvdmpc_cli PRIVATE ${USVDMPC_JEMALLOC_LIBRARY})
endif()

if(USVDMPC_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  file(GLOB USVDMPC_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/*_test.cc)
  add_executable(usvdmpc_tests ${USVDMPC_TEST_SOURCES})
  target_link_libraries(usvdmpc_tests PRIVATE usvdmpc::usvdmpc usvdmpc::search usvdmpc::mpi
                        usvdmpc_testing Ceres::ceres GTest::gtest_main)
  # Tests of internal seams (src/layers/upper_residuals.h) include from src/.
  target_include_directories(usvdmpc_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_options(usvdmpc_tests PRIVATE ${USVDMPC_WARNINGS})
  target_compile_definitions(usvdmpc_tests PRIVATE
    USVDMPC_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
    USVDMPC_CLI="$<TARGET_FILE:usvdmpc_cli>")
  add_dependencies(usvdmpc_tests usvdmpc_cli)
  gtest_discover_tests(usvdmpc_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  # Tests of the CLI and the analysis scripts, as a user runs them.
  file(GLOB USVDMPC_SCRIPT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/*_test.sh)
  foreach(script ${USVDMPC_SCRIPT_TESTS})
    get_filename_component(name ${script} NAME_WE)
    add_test(NAME ${name}
             COMMAND bash ${script} $<TARGET_FILE:usvdmpc_cli> ${CMAKE_CURRENT_SOURCE_DIR}
                     ${CMAKE_BINARY_DIR})
    set_tests_properties(${name} PROPERTIES TIMEOUT 600)
  endforeach()
  # The consumer project links the installed library: under the sanitizers
  # it needs their runtime too.
  if(USVDMPC_SANITIZERS)
    set_tests_properties(consumer_test PROPERTIES
      ENVIRONMENT "USVDMPC_CONSUMER_FLAGS=-fsanitize=address,undefined")
  endif()

  # The readers' fuzz target (tests/fuzz/): libFuzzer needs clang, so it is
  # its own small project, built with clang beside this one; `ctest -L fuzz`
  # runs it for a bounded time.
  if(USVDMPC_BUILD_FUZZERS)
    find_program(USVDMPC_CLANGXX NAMES clang++-14 clang++)
  endif()
  if(USVDMPC_BUILD_FUZZERS AND USVDMPC_CLANGXX)
    include(ExternalProject)
    ExternalProject_Add(usvdmpc_fuzz
      SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/tests/fuzz
      BINARY_DIR ${CMAKE_CURRENT_BINARY_DIR}/fuzz
      CMAKE_ARGS -DCMAKE_CXX_COMPILER=${USVDMPC_CLANGXX} -DCMAKE_BUILD_TYPE=RelWithDebInfo
                 -DUSVDMPC_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}
      INSTALL_COMMAND ""
      BUILD_ALWAYS ON)
    add_test(NAME fuzz_readers
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tests/fuzz/run_fuzz.sh
                     ${CMAKE_CURRENT_BINARY_DIR}/fuzz/readers_fuzz ${CMAKE_CURRENT_SOURCE_DIR}
                     ${CMAKE_CURRENT_BINARY_DIR}/fuzz 60)
    set_tests_properties(fuzz_readers PROPERTIES LABELS fuzz TIMEOUT 300)
    message(STATUS "usvdmpc: ${USVDMPC_CLANGXX} found: the fuzz target is built (ctest -L fuzz)")
  elseif(USVDMPC_BUILD_FUZZERS)
    message(STATUS "usvdmpc: no clang++: the fuzz target is not built")
  endif()
endif()

# Installation: the library with its public headers and the exported target
# usvdmpc::usvdmpc (find_package(usvdmpc)), and the CLI.
include(CMakePackageConfigHelpers)
set(USVDMPC_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/usvdmpc)
install(TARGETS usvdmpc EXPORT usvdmpcTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS usvdmpc_search EXPORT usvdmpcSearchTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS usvdmpc_mpi EXPORT usvdmpcMpiTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS usvdmpc_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/usvdmpc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT usvdmpcTargets NAMESPACE usvdmpc:: DESTINATION ${USVDMPC_CMAKE_DIR})
set_target_properties(usvdmpc_search PROPERTIES EXPORT_NAME search)
set_target_properties(usvdmpc_mpi PROPERTIES EXPORT_NAME mpi)
install(EXPORT usvdmpcSearchTargets NAMESPACE usvdmpc:: DESTINATION ${USVDMPC_CMAKE_DIR})
install(EXPORT usvdmpcMpiTargets NAMESPACE usvdmpc:: DESTINATION ${USVDMPC_CMAKE_DIR})
set(USVDMPC_MPI_REQUIRED OFF)
if(MPI_CXX_FOUND)
  set(USVDMPC_MPI_REQUIRED ON)
endif()
# A static library's private dependencies are linked by whoever links it,
# so the config finds them too: the core's always; the optional targets'
# (usvdmpc::search needs NLopt, usvdmpc::mpi MPI when it was built with it)
# only where they can be found, so that a user without NLopt or MPI still
# links the core.
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/usvdmpcConfig.cmake.in [=[
@PACKAGE_INIT@
include(CMakeFindDependencyMacro)
find_dependency(Eigen3 3.3 NO_MODULE)
find_dependency(nlohmann_json 3.9)
find_dependency(Ceres 2.0)
find_dependency(OpenMP COMPONENTS CXX)
include("${CMAKE_CURRENT_LIST_DIR}/usvdmpcTargets.cmake")
find_package(NLopt 2.4 CONFIG QUIET)
if(NLopt_FOUND)
  include("${CMAKE_CURRENT_LIST_DIR}/usvdmpcSearchTargets.cmake")
  set(usvdmpc_search_FOUND TRUE)
endif()
set(_usvdmpc_mpi_ok TRUE)
if(@USVDMPC_MPI_REQUIRED@)
  find_package(MPI COMPONENTS CXX QUIET)
  set(_usvdmpc_mpi_ok ${MPI_CXX_FOUND})
endif()
if(_usvdmpc_mpi_ok)
  include("${CMAKE_CURRENT_LIST_DIR}/usvdmpcMpiTargets.cmake")
  set(usvdmpc_mpi_FOUND TRUE)
endif()
check_required_components(usvdmpc)
]=])
configure_package_config_file(${CMAKE_CURRENT_BINARY_DIR}/usvdmpcConfig.cmake.in
                              ${CMAKE_CURRENT_BINARY_DIR}/usvdmpcConfig.cmake
                              INSTALL_DESTINATION ${USVDMPC_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/usvdmpcConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/usvdmpcConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/usvdmpcConfigVersion.cmake
        DESTINATION ${USVDMPC_CMAKE_DIR})

if(USVDMPC_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
