#!/usr/bin/env bash
# The pip route (ctest python_pip_venv): a fresh venv over Debian's Python (--system-site-packages:
# numpy, setuptools, wheel), `pip install --no-build-isolation --no-index ./python` (offline), then
# `import occ4d` from that venv alone and a publish / query / plan round trip against a real
# occ4d-server.
# Usage: run_pip_venv.sh SOURCE_DIR BUILD_DIR SERVER_EXE DOMAIN_ID PYTHON [CMAKE_ARGS]
set -euo pipefail
src=$1 build=$2 server=$3 domain=$4 python=$5 cmake_args=${6:-}
work="$build/tests/python/pip"
rm -rf "$work"
mkdir -p "$work"

echo "== venv ($python -m venv --system-site-packages)"
"$python" -m venv --system-site-packages "$work/venv"

echo "== pip install --no-build-isolation --no-index $src/python"
export OCC4D_CMAKE_BUILD_DIR="$work/cmake" CMAKE_ARGS="$cmake_args"
export CMAKE_BUILD_PARALLEL_LEVEL=${CMAKE_BUILD_PARALLEL_LEVEL:-2}
(cd "$work" && "$work/venv/bin/python" -m pip install --no-build-isolation --no-index "$src/python")
# Nothing of the build is left in the source tree.
test ! -e "$src/python/build" && test ! -e "$src/python/occ4d.egg-info"

echo "== import occ4d from the venv and a round trip against occ4d-server on domain $domain"
cd "$work"
env -u PYTHONPATH "$work/venv/bin/python" "$src/tests/python/pip_round_trip.py" "$server" "$domain" "$work/venv"
