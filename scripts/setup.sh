#!/usr/bin/env bash
# One-command set-up on Debian 12: install the missing Debian packages
# (idempotent, --no-install-recommends, nothing when all are present), build
# in Release into build/, then run the main job (`amloc demo`) or, with
# --test, the whole test suite.
#
#   bash scripts/setup.sh          # install, build, run the demo
#   bash scripts/setup.sh --test   # install, build, run every test
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

mode=demo
for arg in "$@"; do
  case "$arg" in
    --test) mode=test ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) echo "setup.sh: unknown argument '$arg'" >&2; exit 2 ;;
  esac
done

packages=(
  cmake make g++ pkg-config
  libeigen3-dev libceres-dev libsuitesparse-dev libgoogle-glog-dev libgflags-dev
  libopencv-dev libnlopt-dev libnlopt-cxx-dev liboctomap-dev
  libcli11-dev nlohmann-json3-dev libyaml-cpp-dev libtbb-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  python3-matplotlib python3-numpy
  python3-dev pybind11-dev python3-pybind11 python3-pytest
  jupyter-nbconvert python3-nbconvert python3-ipykernel
  libjs-three chromium
  librosbag-storage-dev libsensor-msgs-dev libnav-msgs-dev libgeometry-msgs-dev libstd-msgs-dev
  python3-rosbag python3-sensor-msgs
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${#missing[@]} missing Debian packages: ${missing[*]}"
  sudo=""
  if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -q
  $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  echo "setup: all Debian packages present"
fi

# The MAVLink codec's test vectors are checked against the npm package
# node-mavlink (issue 10 names it), when Node.js and npm are there.
if command -v npm >/dev/null 2>&1 && [ ! -f build/npm/node_modules/node-mavlink/package.json ]; then
  echo "setup: npm install node-mavlink@2.3.0 (MAVLink test vectors) into build/npm"
  mkdir -p build/npm
  npm install --prefix build/npm --no-audit --no-fund --loglevel=error node-mavlink@2.3.0 \
    || echo "setup: npm install failed; the live vector test will skip"
fi

jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$jobs"

if [ "$mode" = test ]; then
  ctest --test-dir build --output-on-failure -j"$jobs" --timeout 600
else
  ./build/bin/amloc demo
fi
