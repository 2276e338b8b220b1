#!/usr/bin/env bash
# From a fresh Debian 12 machine: install dependencies, build everything with warnings as
# errors, and run every test (unit, integration with real server and client processes).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${OCC4D_BUILD_DIR:-build}

bash tools/setup-debian.sh
cmake -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOCC4D_WERROR=ON
cmake --build "$BUILD" -j"$(nproc)"
cd "$BUILD"
ctest --output-on-failure -j"$(nproc)" --timeout 900
