#!/usr/bin/env bash
# Installs everything occ4d needs on Debian 12 (bookworm). Idempotent: a second run installs nothing.
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config git
  liboctomap-dev libpcl-dev pcl-tools libeigen3-dev libopencv-dev
  cyclonedds-dev cyclonedds-tools
  libyaml-cpp-dev libcli11-dev libspdlog-dev nlohmann-json3-dev libtbb-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libcpp-httplib-dev
  python3-numpy python3-pandas  # python3-pandas: PandaSet input (tools/import/pandaset_to_occ4d.py)
  chromium
  python3-torch python3-onnx python3-pytest  # model/learned/: training, ONNX export, its tests
  python3-venv python3-pip python3-setuptools python3-wheel  # python/pyproject.toml: pip install in a venv
  pybind11-dev python3-dev cloudcompare octomap-tools octovis python3-pil  # python/, export tool checks
  python3-prometheus-client  # tests/export: /metrics read by the Prometheus project's parser
  iproute2 openssl
  clang-14 libclang-rt-14-dev clang-format clang-tidy ccache
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
  exit 0
fi
echo "setup: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
