#!/usr/bin/env bash
# From a fresh Debian 12 machine: install dependencies, check the formatting, build everything
# with warnings as errors, and run every test (unit, integration with real server and client
# processes); then the unit, integration and robustness tests again under AddressSanitizer +
# UndefinedBehaviorSanitizer, the concurrency tests (ctest label `concurrency`) under
# ThreadSanitizer, and each fuzz target for a short run (tests/fuzz, clang). Each build has its
# own directory. CI (.ci/run) runs this whole script.
#
#   OCC4D_BUILD_DIR    main build dir (default build); the others are <dir>-asan, -tsan, -fuzz
#   OCC4D_SANITIZERS   0 = skip the ASan/UBSan, TSan and fuzz stages (default 1). On a 2-core
#                      machine they need about 80 minutes of compiling the first time (then
#                      ccache keeps them) and about 10 minutes of tests each run.
#   OCC4D_FUZZ_SECONDS seconds per fuzz target in the short run (default 30)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${OCC4D_BUILD_DIR:-build}
JOBS=$(nproc)
SRC=$PWD

bash tools/setup-debian.sh
# ccache (installed by setup) makes the second and later runs rebuild only what changed.
LAUNCHER=()
if command -v ccache >/dev/null; then
  LAUNCHER=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
  # Paths relative to the checkout and no working directory in the hash: a fresh clone in
  # another directory (CI) reuses what earlier builds on this machine compiled.
  export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$SRC} CCACHE_NOHASHDIR=${CCACHE_NOHASHDIR:-1}
  # Four builds (plain, ASan, TSan, fuzz) of a tree that includes PCL and OpenCV overflow
  # ccache's 5 GB default, and an evicted entry costs a cold compile under a sanitizer.
  export CCACHE_MAXSIZE=${CCACHE_MAXSIZE:-20G}
fi
stage() { echo "== $(date -u +%H:%M:%S) $*"; }

stage "format (clang-format --dry-run -Werror, .clang-format)"
# Every C++ file the repository tracks; the fix is `tools/format.sh`.
git ls-files '*.cpp' '*.hpp' '*.h' | xargs clang-format --dry-run -Werror

stage "build ($BUILD)"
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOCC4D_WERROR=ON "${LAUNCHER[@]}"
cmake --build "$BUILD" -j"$JOBS"
stage "every test"
(cd "$BUILD" && ctest --output-on-failure -j"$JOBS" --timeout 900)

if [ "${OCC4D_SANITIZERS:-1}" = 0 ]; then
  stage "done (sanitizer and fuzz stages skipped: OCC4D_SANITIZERS=0)"
  exit 0
fi

# The tests that run under the sanitizers, with what they need. Export, render, dashboard and
# simulator suites (OpenCV, PCL, Chromium) stay in the plain stage: none of them takes input from
# a peer, and building them twice more would double CI time.
# test_many_clients (128 CLI processes) and test_participant_limit (a domain's worth of
# participants) test the machine's limits, not occ4d's memory safety: plain stage only.
SAN_TESTS=(test_model_core test_server_core test_server_config test_forecast test_planner test_metrics
           test_server_daemon test_integration test_isolation test_plan_paths test_robustness_frames
           test_hostile_requests test_fuzz_peer)
SAN_TARGETS=("${SAN_TESTS[@]}" occ4d-server occ4d occ4d_fuzz_peer)
# Sanitized Cyclone/TBB are not available: their own threads and allocations are not checked.
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export TSAN_OPTIONS="suppressions=$SRC/tools/tsan.supp:halt_on_error=1:second_deadlock_stack=1"

stage "build with ASan + UBSan ($BUILD-asan)"
cmake -S . -B "$BUILD-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOCC4D_WERROR=ON \
  "-DOCC4D_SANITIZE=address;undefined" "${LAUNCHER[@]}"
cmake --build "$BUILD-asan" -j"$JOBS" --target "${SAN_TARGETS[@]}"
stage "unit, integration and robustness tests under ASan + UBSan"
# Tests of suites not built here show up as *_NOT_BUILT, and the script-driven tests below need
# programs or modules this subset does not build: left out on purpose (see above).
SAN_EXCLUDE='_NOT_BUILT|python_pytest|python_pip_venv|package_consumer|LearnedPython'
(cd "$BUILD-asan" && ctest --output-on-failure -j"$JOBS" --timeout 900 -E "$SAN_EXCLUDE")

stage "build with TSan ($BUILD-tsan)"
cmake -S . -B "$BUILD-tsan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOCC4D_WERROR=ON \
  -DOCC4D_SANITIZE=thread "${LAUNCHER[@]}"
cmake --build "$BUILD-tsan" -j"$JOBS" --target "${SAN_TARGETS[@]}"
stage "concurrency tests under TSan"
(cd "$BUILD-tsan" && ctest --output-on-failure -j"$JOBS" --timeout 900 -L concurrency -E "$SAN_EXCLUDE")

stage "fuzz targets, ${OCC4D_FUZZ_SECONDS:-30} s each ($BUILD-fuzz, clang)"
cmake -S . -B "$BUILD-fuzz" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOCC4D_FUZZ=ON \
  -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 "-DOCC4D_FUZZ_SECONDS=${OCC4D_FUZZ_SECONDS:-30}" \
  "${LAUNCHER[@]}"
cmake --build "$BUILD-fuzz" -j"$JOBS" --target occ4d_fuzz_seeds fuzz_frames fuzz_requests
(cd "$BUILD-fuzz" && ctest --output-on-failure -L fuzz)
stage "done"
