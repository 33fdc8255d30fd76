#!/usr/bin/env bash
# Builds the libFuzzer targets (clang-14, -fsanitize=fuzzer,address,undefined; the libraries
# with ASan + UBSan and coverage) into build-fuzz/ and runs each for SECONDS (default 60) on a
# copy of its checked-in corpus. New inputs stay in build-fuzz/corpus/<target>/; a crash leaves
# build-fuzz/crash-* and fails the run. Usage: scripts/fuzz.sh [SECONDS] [JOBS]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
jobs="${2:-1}"
WHEELGAIT_DEPS_FUZZ=1 bash scripts/deps.sh
san="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-14 \
  -DWHEELGAIT_FUZZ=ON -DWHEELGAIT_BUILD_BENCHMARKS=OFF \
  -DCMAKE_CXX_FLAGS="$san -fsanitize=fuzzer-no-link" >/dev/null
cmake --build build-fuzz -j"$(nproc)" --target dispatch_fuzz set_state_fuzz \
  >build-fuzz/build.log 2>&1 || { tail -n 40 build-fuzz/build.log; exit 1; }
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
for t in dispatch set_state; do
  mkdir -p "build-fuzz/corpus/$t"
  cp -n tests/fuzz/corpus/$t/* "build-fuzz/corpus/$t/" 2>/dev/null || true
  echo "fuzz: $t for $seconds s" >&2
  (cd build-fuzz && "bin/${t}_fuzz" -max_total_time="$seconds" -jobs="$jobs" -workers="$jobs" \
    -timeout=10 -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 "corpus/$t" \
    2>&1 | tee "fuzz-$t.log" | grep -E "^(#[0-9]+ +DONE|stat::|==[0-9]+==ERROR|SUMMARY)" || true)
  if compgen -G "build-fuzz/crash-*" >/dev/null || compgen -G "build-fuzz/leak-*" >/dev/null ||
     compgen -G "build-fuzz/timeout-*" >/dev/null; then
    echo "fuzz: $t found a crash, leak or timeout (build-fuzz/)" >&2
    exit 1
  fi
done
