# Fuzz targets (tests/fuzz/*_fuzz.cc). With -DWHEELGAIT_FUZZ=ON (clang: CXX=clang++-14) each is
# a libFuzzer binary built with -fsanitize=fuzzer,address,undefined (scripts/fuzz.sh runs them).
# Always: each target is linked with replay_main.cc into <target>_replay, and the ctest test
# fuzz_corpus_<target> replays its checked-in corpus (tests/fuzz/corpus/<name>/), any compiler.
option(WHEELGAIT_FUZZ "Build the libFuzzer targets (needs clang)" OFF)

add_executable(make_corpus make_corpus.cc)
target_link_libraries(make_corpus PRIVATE wheelgait::server_lib wheelgait_warnings)

foreach(name dispatch set_state)
  add_executable(${name}_replay ${name}_fuzz.cc replay_main.cc)
  target_link_libraries(${name}_replay PRIVATE wheelgait::server_lib wheelgait_warnings)
  add_test(NAME fuzz_corpus_${name}
           COMMAND ${name}_replay ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set_tests_properties(fuzz_corpus_${name} PROPERTIES TIMEOUT 300)
  if(WHEELGAIT_FUZZ)
    add_executable(${name}_fuzz ${name}_fuzz.cc)
    target_compile_options(${name}_fuzz PRIVATE -fsanitize=fuzzer,address,undefined
                           -fno-sanitize-recover=undefined)
    target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_libraries(${name}_fuzz PRIVATE wheelgait::server_lib wheelgait_warnings)
  endif()
endforeach()
