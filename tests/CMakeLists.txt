# One GoogleTest executable per test file; each file tests one source file.
find_package(GTest REQUIRED)
include(GoogleTest)

function(wheelgait_add_tests dir)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*_test.cc)
  foreach(src ${sources})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main wheelgait_warnings)
    target_compile_definitions(${name} PRIVATE
      WHEELGAIT_CLI="$<TARGET_FILE:wheelgait>" WHEELGAIT_BINARY_DIR="${CMAKE_BINARY_DIR}")
    set(properties TIMEOUT 600)
    if(name STREQUAL "server_pool_test")  # latency bounds: alone on the cores
      list(APPEND properties RUN_SERIAL TRUE)
    endif()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES ${properties})
    # Tests that run the programs need them built.
    add_dependencies(${name} wheelgait)
    if(TARGET wheelgait-server)
      add_dependencies(${name} wheelgait-server)
    endif()
  endforeach()
endfunction()

wheelgait_add_tests(env LIBS wheelgait::env)
wheelgait_add_tests(cli LIBS wheelgait_cli)
if(TARGET wheelgait::server_lib)
  wheelgait_add_tests(server LIBS wheelgait::server_lib wheelgait::client)
  add_subdirectory(fuzz)
  # Issue 17: short versions of the load and fault scripts (Debian's Python, python3-zmq).
  if(EXISTS /usr/bin/python3)
    add_test(NAME load_test_script COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/load_test.py
             --clients 8 --requests 500 --build ${CMAKE_BINARY_DIR} --max-seconds 300)
    add_test(NAME fault_test_script
             COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/fault_test.py)
    set_tests_properties(load_test_script fault_test_script PROPERTIES RUN_SERIAL TRUE TIMEOUT 600)
  endif()
endif()

if(WHEELGAIT_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*_bench.cc)
  foreach(src ${bench_sources})
    get_filename_component(name ${src} NAME_WE)
    if(name MATCHES "^server_" AND NOT TARGET wheelgait::server_lib)
      continue()
    endif()
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE wheelgait::env benchmark::benchmark wheelgait_warnings)
    target_compile_definitions(${name} PRIVATE WHEELGAIT_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                               WHEELGAIT_BINARY_DIR="${CMAKE_BINARY_DIR}")
    if(TARGET wheelgait::server_lib)
      target_link_libraries(${name} PRIVATE wheelgait::server_lib wheelgait::client)
    endif()
  endforeach()
endif()
