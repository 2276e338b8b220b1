#!/usr/bin/env bash
# The package test: install occ4d's client package (component occ4d_dev) into a fresh prefix in
# the build tree, configure and build tests/package/consumer against it alone, start a real
# occ4d-server and run the consumer against it.
# Then the same for tests/package/consumer_model, which links the model libraries (components
# forecast, planner, map, metrics) and runs without a server.
# Usage: run_consumer.sh BUILD_DIR CONSUMER_SOURCE_DIR SERVER_EXE DOMAIN_ID [MODEL_CONSUMER_SOURCE_DIR]
set -euo pipefail
build=$1 src=$2 server=$3 domain=$4 model_src=${5:-}
work="$build/tests/package/work"
rm -rf "$work"
mkdir -p "$work"
prefix="$work/prefix"

echo "== install occ4d_dev into $prefix"
cmake --install "$build" --component occ4d_dev --prefix "$prefix"
# The consumer must find occ4d only through the fresh prefix, not the build tree.
test -f "$prefix/lib/cmake/occ4d/occ4dConfig.cmake" || test -f "$prefix/lib64/cmake/occ4d/occ4dConfig.cmake"

echo "== configure and build the consumer"
cmake -S "$src" -B "$work/build" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_FIND_PACKAGE_NO_PACKAGE_REGISTRY=ON
cmake --build "$work/build" -j1

if [ -n "$model_src" ]; then
  echo "== configure, build and run the model libraries' consumer"
  cmake -S "$model_src" -B "$work/build-model" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_FIND_PACKAGE_NO_PACKAGE_REGISTRY=ON
  cmake --build "$work/build-model" -j1
  "$work/build-model/occ4d_model_consumer"
fi

echo "== run it against occ4d-server on domain $domain"
"$server" --domain "$domain" --log-level warn --set forecaster=none > "$work/server.log" 2>&1 &
server_pid=$!
trap 'kill $server_pid 2>/dev/null || true; wait $server_pid 2>/dev/null || true' EXIT
"$work/build/occ4d_consumer" "$domain"
