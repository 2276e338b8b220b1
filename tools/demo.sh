#!/usr/bin/env bash
# The main job on its embedded default, from a fresh Debian 12 machine:
# install dependencies, build, start occ4d-server (with its own kinematic forecaster), feed it
# what perception observes of the built-in moving scene, ask it real questions with the occ4d CLI
# (occupancy, flow, boxes, a plan, a forecast-plan rollout), print the answers, stop cleanly.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${OCC4D_BUILD_DIR:-build}
DOMAIN=${OCC4D_DEMO_DOMAIN:-17}

bash tools/setup-debian.sh
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$BUILD" -j"$(nproc)" --target occ4d-server occ4d occ4d-scene

SERVER="$BUILD/server/daemon/occ4d-server"
CLI="$BUILD/client/cli/occ4d"
SCENE="$BUILD/tools/scene/occ4d-scene"
q() { echo "\$ occ4d $*"; "$CLI" --domain "$DOMAIN" "$@"; }

"$SERVER" --domain "$DOMAIN" --set status_log_period_s=0 &
server_pid=$!
trap 'kill -INT $server_pid 2>/dev/null || true' EXIT

echo
echo "== the scene: a lead car (8 m/s), an oncoming car (-10 m/s), a crossing pedestrian, a parked truck; ego at 5 m/s"
"$SCENE" --truth --frames 6 --horizon 3 | sed -n '6,9p'
echo
echo "== perception publishes 6 observations (t = 0.0 .. 2.5 s); the server forecasts 4 steps from each and fuses"
"$SCENE" --domain "$DOMAIN" --frames 6 --rate 2 --mode observed
q status --wait-stamp 2.5 | head -3

echo
echo "== 'now' is t = 2.5 s, the lead car is at x = 40. Where will it be in 1.5 s (truth: x = 52)?"
q query 40 0 -1  52 0 -1  57 0 -1  52 3 -1 --t 1.5
echo
echo "== flow at the lead car now: backward flow points back along its motion; follow it 1.5 s"
q flow 40 0 -1 --t 0 --follow 1.5
echo
echo "== occupied voxels in a box around where the lead car will be in 1 s (truth: x = 48)"
q box 44 -2 -1.5 52 2 1 --t 1
echo
echo "== the safest trajectory over the next 2 s, keeping the lane"
q plan --command forward --horizon 4 --top-k 2
echo
echo "== continuous forecasting and planning: plan, condition the forecaster on the plan, forecast, plan again"
q rollout --steps 3 --command forward

kill -INT $server_pid
wait $server_pid
trap - EXIT
echo
echo "demo done: server stopped cleanly"
