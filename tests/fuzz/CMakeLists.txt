# The readers' fuzz target: libFuzzer with clang (Debian's clang-14 and
# libclang-rt-14-dev), ASan and UBSan, no recovery. Its own project because
# the main build may use another compiler; the main CMakeLists.txt builds it
# as an external project when clang is found. Only the readers' sources are
# compiled in: no Ceres, no solver.
cmake_minimum_required(VERSION 3.18)
project(usvdmpc_fuzz LANGUAGES CXX)

if(NOT USVDMPC_SOURCE_DIR)
  get_filename_component(USVDMPC_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
endif()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.9 REQUIRED)

set(src ${USVDMPC_SOURCE_DIR}/src)
add_executable(readers_fuzz readers_fuzz.cc
  ${src}/base/errors.cc ${src}/base/files.cc ${src}/base/json.cc
  ${src}/model/scenario.cc ${src}/model/vessel.cc ${src}/model/formation.cc ${src}/model/path.cc
  ${src}/net/topology.cc
  ${src}/io/scenario_reader.cc ${src}/io/reader_conditions.cc ${src}/io/reader_formation.cc
  ${src}/io/reader_layers.cc ${src}/io/reader_network.cc ${src}/io/reader_vessels.cc
  ${src}/io/scenario_paths.cc ${src}/io/scenario_writer.cc
  ${src}/mc/sweep.cc)
target_compile_features(readers_fuzz PRIVATE cxx_std_20)
target_include_directories(readers_fuzz PRIVATE ${USVDMPC_SOURCE_DIR}/include ${src})
target_link_libraries(readers_fuzz PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json)
set(fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
target_compile_options(readers_fuzz PRIVATE ${fuzz_flags})
target_link_options(readers_fuzz PRIVATE ${fuzz_flags})
# Relative base scenarios of sweep inputs ("scenario": "paper.json") resolve
# against experiments/, as the shipped sweeps do.
target_compile_definitions(readers_fuzz PRIVATE
  USVDMPC_EXPERIMENTS_DIR="${USVDMPC_SOURCE_DIR}/experiments")
