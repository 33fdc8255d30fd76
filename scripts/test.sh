#!/usr/bin/env bash
# All tests from scratch: packages, a fresh build, the C++ suite under ctest, the Python tests.
set -euo pipefail
cd "$(dirname "$0")/.."
rm -rf build
bash scripts/build.sh
(cd build && ctest --output-on-failure -j"$(nproc)")
if compgen -G "clients/python/tests/test_*.py" >/dev/null; then
  WHEELGAIT_BUILD_DIR="$PWD/build" PYTHONPATH="$PWD/clients/python" \
    /usr/bin/python3 -m pytest -q clients/python/tests
fi
