#!/bin/sh
# Before/after in one command: runs `occ4d-bench all --json` of a baseline build and of a new
# build alternately, ROUNDS times each (so both see the same phases of a shared machine), and
# prints every figure's median over the rounds for both, with new / base.
#   tools/bench/compare.sh BASE_BUILD_DIR NEW_BUILD_DIR [ROUNDS] [occ4d-bench args...]
# Each build's occ4d-bench starts its own build's occ4d-server. The runs' JSON is kept in
# $OCC4D_COMPARE_OUT (default /tmp/occ4d-compare) as base-<r>.json, new-<r>.json.
set -eu
if [ $# -lt 2 ]; then
  sed -n '2,7p' "$0"
  exit 2
fi
base=$1
new=$2
shift 2
rounds=3
if [ $# -gt 0 ]; then
  rounds=$1
  shift
fi
out=${OCC4D_COMPARE_OUT:-/tmp/occ4d-compare}
mkdir -p "$out"
r=1
while [ "$r" -le "$rounds" ]; do
  for side in base new; do
    if [ "$side" = base ]; then dir=$base; else dir=$new; fi
    echo "round $r/$rounds: $side ($dir)" >&2
    # Each side's bench starts that side's server (not the one its build dir was configured with,
    # which a copied or moved baseline would no longer match).
    OCC4D_BENCH_SERVER="$dir/server/daemon/occ4d-server" \
      "$dir/tools/bench/occ4d-bench" all --json "$@" >"$out/$side-$r.json" 2>"$out/$side-$r.log"
  done
  r=$((r + 1))
done
/usr/bin/python3 - "$out" "$rounds" <<'PY'
import json, statistics, sys
out, rounds = sys.argv[1], int(sys.argv[2])
runs = {s: [json.load(open(f"{out}/{s}-{r}.json")) for r in range(1, rounds + 1)] for s in ("base", "new")}
def med(side, suite, key):
    vals = [r[suite][key] for r in runs[side] if suite in r and key in r[suite] and r[suite][key] is not None]
    if not vals:
        return None
    if isinstance(vals[0], bool):
        return f"{sum(vals)}/{len(vals)}"
    return statistics.median(vals)
summary = {}
print(f"{'figure':44} {'base':>12} {'new':>12} {'new/base':>9}   (median of {rounds} alternated rounds each)")
for suite in runs["new"][0]:
    for key in runs["new"][0][suite]:
        b, n = med("base", suite, key), med("new", suite, key)
        ratio = n / b if isinstance(b, float) and isinstance(n, float) and b else None
        fmt = lambda v: "-" if v is None else (v if isinstance(v, str) else f"{v:.4g}")
        print(f"{suite + '.' + key:44} {fmt(b):>12} {fmt(n):>12} {fmt(ratio):>9}")
        summary[f"{suite}.{key}"] = {"base": b, "new": n, "new_over_base": ratio}
json.dump(summary, open(f"{out}/compare.json", "w"), indent=1)
PY
