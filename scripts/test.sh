#!/usr/bin/env bash
# All tests from scratch: packages, a fresh build, the C++ suite under ctest, the Python tests.
set -euo pipefail
cd "$(dirname "$0")/.."
rm -rf build
bash scripts/build.sh
(cd build && ctest --output-on-failure -j"$(nproc)")
# The Python package as a learner installs it: a venv on Debian's Python, pip offline, then
# pytest from outside the source tree so that the installed package is the one imported.
if compgen -G "clients/python/tests/test_*.py" >/dev/null; then
  venv="$PWD/build/python-venv"
  /usr/bin/python3 -m venv --system-site-packages "$venv"
  rm -rf clients/python/build clients/python/wheelgait.egg-info
  "$venv/bin/pip" install --no-build-isolation --no-index --quiet ./clients/python
  rm -rf clients/python/build clients/python/wheelgait.egg-info
  (cd build && WHEELGAIT_BUILD_DIR="$PWD" WHEELGAIT_EXPECT_INSTALLED=1 \
    "$venv/bin/python" -m pytest -q -p no:cacheprovider ../clients/python/tests)
fi
