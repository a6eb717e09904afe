#!/usr/bin/env bash
# Build and run the whole test suite under AddressSanitizer +
# UndefinedBehaviorSanitizer (build tree build-asan/).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
jobs=$(nproc 2>/dev/null || echo 2)
cmake --preset asan
cmake --build --preset asan -j"$jobs"
ctest --preset asan -j"$jobs"
