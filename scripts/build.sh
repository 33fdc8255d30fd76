#!/usr/bin/env bash
# Installs missing packages, then configures and builds wheelgait (Release) into build/.
# The compiler's output goes to build/build.log and is printed only if the build fails.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DWHEELGAIT_WERROR=ON "$@" >/dev/null
echo "wheelgait: building (log in build/build.log)" >&2
if ! cmake --build build -j"$(nproc)" >build/build.log 2>&1; then
  tail -n 60 build/build.log >&2
  echo "wheelgait: the build failed; the whole log is build/build.log" >&2
  exit 1
fi
