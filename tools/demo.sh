#!/usr/bin/env bash
# The main job on its embedded default, from a fresh Debian 12 machine:
# install dependencies, build, start occ4d-server, feed it the built-in moving-box scene,
# ask it real questions with the occ4d CLI, print the answers, and stop it cleanly.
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

"$SERVER" --domain "$DOMAIN" --set status_log_period_s=0 &
server_pid=$!
trap 'kill -INT $server_pid 2>/dev/null || true' EXIT

echo
echo "== the scene: a lead car (8 m/s), an oncoming car, a crossing pedestrian, a parked truck; ego at 5 m/s"
"$SCENE" --truth --frames 6 --horizon 3 | sed -n '6,9p'
echo
echo "== publishing 6 oracle forecasts (t0 = 0.0 .. 2.5 s, 6 steps of 0.5 s each)"
"$SCENE" --domain "$DOMAIN" --frames 6 --rate 4 --horizon 6
"$CLI" --domain "$DOMAIN" status --wait-fused 6

echo
echo "== 'now' is t = 2.5 s. Where will the lead car be in 1.5 s (t = 4.0 s: x = 20 + 8 * 4 = 52 m)?"
"$CLI" --domain "$DOMAIN" query 52 0 -1  57 0 -1  52 3 -1 --t 1.5
echo
echo "== is the oncoming car's lane (y = 3.5) free at x = 25 now, and in 1 s (it drives -x at 10 m/s, now at x = 20)?"
"$CLI" --domain "$DOMAIN" query 25 3.5 -1 20 3.5 -1 --t 0
"$CLI" --domain "$DOMAIN" query 25 3.5 -1 10 3.5 -1 --t 1
echo
echo "== flow at the lead car now (x = 40): backward flow points back along its motion; follow it 1.5 s"
"$CLI" --domain "$DOMAIN" flow 40 0 -1 --t 0 --follow 1.5
echo
echo "== occupied voxels around the pedestrian crossing at x = 30 in 1 s"
"$CLI" --domain "$DOMAIN" box 28 -6 -1.5 32 2 1 --t 1

kill -INT $server_pid
wait $server_pid
trap - EXIT
echo
echo "demo done: server stopped cleanly"
