cmake_minimum_required(VERSION 3.20)
project(wheelgait VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# No contraction of a * b + c into FMA where a -march or a compiler would allow it: sin_cos2's
# SSE2 lanes equal sin_cos bit for bit only if neither is fused, and the results stay the same
# numbers on every x86-64.
add_compile_options(-ffp-contract=off)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(WHEELGAIT_WERROR "Treat warnings as errors" OFF)
option(WHEELGAIT_BUILD_TESTS "Build the tests" ON)
option(WHEELGAIT_BUILD_BENCHMARKS "Build the benchmarks" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Boost 1.74 REQUIRED)
find_package(Threads REQUIRED)

add_library(wheelgait_warnings INTERFACE)
target_compile_options(wheelgait_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                       $<$<BOOL:${WHEELGAIT_WERROR}>:-Werror>)

add_subdirectory(env)
# The ZeroMQ server and the clients (protobuf and ZeroMQ are needed from here on only).
option(WHEELGAIT_BUILD_SERVER "Build the ZeroMQ server and clients" ON)
if(WHEELGAIT_BUILD_SERVER)
  foreach(dir proto server clients/cpp clients/python)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
      add_subdirectory(${dir})
    endif()
  endforeach()
endif()

if(WHEELGAIT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
