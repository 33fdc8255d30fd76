#!/usr/bin/env bash
# One command: the whole ctest suite built and run under ASan + UBSan (LeakSanitizer included),
# then the thread pool and the batched environments under TSan. Builds into build-asan/ and
# build-tsan/ (gcc, RelWithDebInfo). Any report fails the run. Extra arguments go to cmake.
# Long (the whole project twice): run it as a script, not in CI's ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
jobs="$(nproc)"
common=(-DCMAKE_BUILD_TYPE=RelWithDebInfo -DWHEELGAIT_BUILD_BENCHMARKS=OFF -DWHEELGAIT_WERROR=ON)

echo "sanitize: ASan + UBSan build (build-asan/, log in build-asan/build.log)" >&2
# GCC 12 reports std::regex's std::function as maybe-uninitialized under ASan (a false positive
# in libstdc++, with -Werror fatal): that one warning is off in the sanitizer builds.
flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
flags+=" -Wno-maybe-uninitialized"
cmake -S . -B build-asan "${common[@]}" -DCMAKE_CXX_FLAGS="$flags" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" "$@" >/dev/null
cmake --build build-asan -j"$jobs" >build-asan/build.log 2>&1 || { tail -n 40 build-asan/build.log; exit 1; }
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
(cd build-asan && ctest --output-on-failure -j2)

echo "sanitize: TSan build of the thread pool and batch tests (build-tsan/)" >&2
cmake -S . -B build-tsan "${common[@]}" -DWHEELGAIT_BUILD_SERVER=OFF \
  -DCMAKE_CXX_FLAGS="-fsanitize=thread -fno-omit-frame-pointer -Wno-maybe-uninitialized" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=thread" "$@" >/dev/null
cmake --build build-tsan -j"$jobs" --target thread_pool_test vector_env_test sweep_test \
  >build-tsan/build.log 2>&1 || { tail -n 40 build-tsan/build.log; exit 1; }
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1"
for t in thread_pool_test vector_env_test sweep_test; do
  build-tsan/bin/$t --gtest_brief=1
done
echo "sanitize: clean" >&2
