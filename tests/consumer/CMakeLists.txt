# A user's project: finds the installed library (cmake --install) and links
# usvdmpc::usvdmpc. Built and run by tests/consumer_test.sh.
cmake_minimum_required(VERSION 3.18)
project(usvdmpc_consumer LANGUAGES CXX)

find_package(usvdmpc 0.1 REQUIRED)
message(STATUS "consumer: found usvdmpc ${usvdmpc_VERSION} in ${usvdmpc_DIR}")
# The optional targets exist only where their dependencies were found.
foreach(part search mpi)
  if(TARGET usvdmpc::${part})
    message(STATUS "consumer: usvdmpc::${part} available")
  else()
    message(STATUS "consumer: usvdmpc::${part} not available")
  endif()
endforeach()

add_executable(consumer consumer.cc)
target_link_libraries(consumer PRIVATE usvdmpc::usvdmpc)
