#!/usr/bin/env bash
# The main job on its embedded default, from a fresh Debian 12 machine:
# install dependencies, build, start occ4d-server (with its own kinematic forecaster), feed it
# what perception observes of the built-in moving scene, ask it real questions with the occ4d CLI
# (occupancy, flow, boxes, a plan, a forecast-plan rollout), print the answers, stop cleanly.
#
# tools/demo.sh --real [DIR]: the same server on a real driving sequence instead (DIR in the
# import format, default ../shared/data/nuscenes-lidarseg-sequence, or a PandaSet scene such as
# ../shared/data/pandaset-002, auto-detected; it needs python3-pandas): occ4d-import converts it,
# occ4d-replay publishes its sweeps (with what each one observed) at recorded time, and the
# server is asked about points whose truth the data knows, picked from the data at run time.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${OCC4D_BUILD_DIR:-build}
DOMAIN=${OCC4D_DEMO_DOMAIN:-17}
REAL=""
if [[ "${1:-}" == "--real" ]]; then
  REAL=${2:-../shared/data/nuscenes-lidarseg-sequence}
  [[ -d "$REAL" ]] || { echo "demo: no sequence at '$REAL' (tools/demo.sh --real DIR: the import format or a PandaSet scene, docs/IMPORT.md)" >&2; exit 2; }
elif [[ $# -gt 0 ]]; then
  echo "usage: tools/demo.sh [--real [DIR]]" >&2
  exit 2
fi

bash tools/setup-debian.sh
if [[ -n "$REAL" ]]; then
  cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release > /dev/null
  cmake --build "$BUILD" -j"$(nproc)" --target occ4d-server occ4d occ4d-import occ4d-replay
  SERVER="$BUILD/server/daemon/occ4d-server"
  CLI="$BUILD/client/cli/occ4d"
  REPLAY="$BUILD/tools/replay/occ4d-replay"
  work=$(mktemp -d)
  server_pid=""
  trap '[[ -n $server_pid ]] && kill -INT $server_pid 2>/dev/null; rm -rf "$work"' EXIT
  echo "== importing $REAL (semantic occupancy, flow, poses, what each sweep observed)"
  # Observations up to each window's present (not --observe-all): the newest frame is then the
  # last present, whose parked and moving cars the probes name (with --observe-all the last frame
  # is 2 s later, when this sequence's parked car has pulled out).
  "$BUILD/tools/import/occ4d-import" "$REAL" -o "$work/set"
  "$SERVER" --domain "$DOMAIN" --set status_log_period_s=0 &
  server_pid=$!
  echo
  echo "== replaying every sweep as an observation at its recorded time; the server forecasts and fuses each"
  "$REPLAY" "$work/set" --domain "$DOMAIN"
  "$CLI" --domain "$DOMAIN" status | head -3
  echo
  echo "== points whose truth the data knows (picked from it now: occ4d-replay --probes)"
  "$REPLAY" "$work/set" --probes | tee "$work/probes.txt"
  wrong=0
  ask() {  # name x y z t expected
    echo "\$ occ4d query $2 $3 $4 --t $5"
    "$CLI" --domain "$DOMAIN" query "$2" "$3" "$4" --t "$5"
    local state
    state=$("$CLI" --domain "$DOMAIN" --json query "$2" "$3" "$4" --t "$5" |
      /usr/bin/python3 -c 'import json, sys; print(json.load(sys.stdin)[0]["state"])')
    if [[ "$state" == "$6" ]]; then echo "   $1: truth $6, answered $state: right"
    else echo "   $1: truth $6, answered $state: WRONG"; wrong=$((wrong + 1)); fi
  }
  while read -r -u 3 name x y z _; do
    case "$name" in
      parked_car) echo; echo "== a parked car, now"; ask "$name" "$x" "$y" "$z" 0 occupied ;;
      moving_car) echo; echo "== the moving car, now (its flow: where it came from, how fast)"
                  ask "$name" "$x" "$y" "$z" 0 occupied
                  echo "\$ occ4d flow $x $y $z --t 0 --follow 1"; "$CLI" --domain "$DOMAIN" flow "$x" "$y" "$z" --t 0 --follow 1 ;;
      unobserved) echo; echo "== a voxel no sweep observed: unknown, not free"; ask "$name" "$x" "$y" "$z" 0 unknown ;;
      missing) echo "demo: a probe is missing (see above)"; wrong=$((wrong + 1)) ;;
    esac
  done 3< "$work/probes.txt"
  kill -INT $server_pid
  wait $server_pid
  server_pid=""
  echo
  if [[ $wrong -eq 0 ]]; then echo "demo done: every answer matched the data; server stopped cleanly"
  else echo "demo done: $wrong answer(s) did not match the data"; exit 1; fi
  exit 0
fi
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
