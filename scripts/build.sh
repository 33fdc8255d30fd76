#!/usr/bin/env bash
# Installs missing packages, then configures and builds wheelgait (Release) into build/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DWHEELGAIT_WERROR=ON "$@" >/dev/null
cmake --build build -j"$(nproc)"
