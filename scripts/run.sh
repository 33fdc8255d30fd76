#!/usr/bin/env bash
# The main job on the default embedded configuration. Builds if needed, then: with the server
# built, starts wheelgait-server on loopback and runs the demo client against it; otherwise runs
# the paper's Table II rollout.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
bin=build/bin
if [ -x "$bin/wheelgait-server" ] && [ -x "$bin/wheelgait-demo-client" ]; then
  port=${WHEELGAIT_PORT:-5555}
  endpoint="tcp://127.0.0.1:$port"
  "$bin/wheelgait-server" --bind "$endpoint" &
  server=$!
  trap 'kill -TERM $server 2>/dev/null; wait $server 2>/dev/null || true' EXIT
  "$bin/wheelgait-demo-client" --endpoint "$endpoint"
else
  "$bin/wheelgait" rollout --phi 0.05 --alpha 0.5 --tset 1.12842 --dtheta-minus 1.5 --strides 20
fi
