#!/usr/bin/env bash
# Build and run the whole test suite under AddressSanitizer +
# UndefinedBehaviorSanitizer (CMake preset `asan`, build tree build-asan/).
#
# Usage: bash scripts/sanitize.sh [-jN]     (default: -j$(nproc))
#
# Two ctest passes:
#  1. every C++ test (gtest units, CLI integration, viz, rosio) with the
#     preset's environment: leak detection on, abort on the first ASan or
#     UBSan report;
#  2. the python.* tests (pytest on tests/python and the notebooks). The
#     interpreter /usr/bin/python3 is not instrumented, so the ASan runtime
#     has to come first in the process: it is preloaded (LD_PRELOAD) for this
#     pass, together with libstdc++ (else ASan's __cxa_throw interceptor finds
#     no real __cxa_throw at start-up, libstdc++ arriving later with the
#     extension, and the first C++ exception aborts with "CHECK failed:
#     asan_interceptors.cpp ... real___cxa_throw"). Leak detection is off there: CPython keeps its objects alive at
#     exit by design and every allocation of the bindings has Python frames
#     on its stack, so LeakSanitizer could only report (or, with a
#     suppression, hide) the interpreter. Leaks of the C++ code are covered
#     by pass 1; pass 2 checks memory errors and undefined behaviour in the
#     bindings and in the amloc CLI the notebooks and tests call.
# The script exits non-zero when either pass fails; both always run.
#
# Cost (session 5, 2026-12-19, 2 cores at load 5-8 shared with other jobs;
# sanitizer flags miss the Release ccache): the build of the libraries and
# the sim and online tests alone took about 75 min; every test process spends about
# 3 s starting under ASan, and the simulated flights run 9-14x slower than
# in Release (FlightLoop.IntegralTermHoldsTheReferenceInASteadyWind 506 s
# against 51 s, FlightLoop.CollisionChecksOnTheBodyBallKeepItOffTheWalls 340 s
# against 34 s, FlightLoop.ASeedReproducesTheFlight 158 s against 17 s,
# FlightLoopOdometry.InitialisesAndFliesOnLinkOdometryWithoutImu 118 s): allow
# hours, not minutes, for the whole suite on such a machine.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

jobs=$(nproc 2>/dev/null || echo 2)
for arg in "$@"; do
  case "$arg" in
    -j[0-9]*) jobs=${arg#-j} ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
    *) echo "sanitize.sh: unknown argument: $arg (usage: sanitize.sh [-jN])" >&2; exit 2 ;;
  esac
done

build=build-asan
asan_common="abort_on_error=1"
ubsan_options="print_stacktrace=1:halt_on_error=1"

start=$(date +%s)
cmake --preset asan
cmake --build --preset asan -j"$jobs"
built=$(date +%s)

status=0
echo "== pass 1: C++ tests (ASan + UBSan + LeakSanitizer)"
ctest --preset asan -j"$jobs" -E '^python\.' || status=1
pass1=$(date +%s)

if ctest --test-dir "$build" -N -R '^python\.' | grep -q 'Total Tests: [1-9]'; then
  cxx=$(sed -n 's/^CMAKE_CXX_COMPILER:[A-Z]*=//p' "$build/CMakeCache.txt")
  libasan=$("${cxx:-c++}" -print-file-name=libasan.so)
  if [[ ! -e "$libasan" ]]; then
    echo "sanitize.sh: cannot find the ASan runtime of ${cxx:-c++} (libasan.so)" >&2
    exit 1
  fi
  libasan=$(readlink -f "$libasan")
  libstdcxx=$(readlink -f "$("${cxx:-c++}" -print-file-name=libstdc++.so.6)")
  preload="$libasan:$libstdcxx"
  echo "== pass 2: python tests (LD_PRELOAD=$preload, leak detection off)"
  LD_PRELOAD="$preload" \
  ASAN_OPTIONS="detect_leaks=0:$asan_common" \
  UBSAN_OPTIONS="$ubsan_options" \
    ctest --test-dir "$build" -R '^python\.' -j"$jobs" --output-on-failure --timeout 1200 \
    || status=1
else
  echo "== pass 2: no python.* tests configured (bindings not built), skipped"
fi
end=$(date +%s)

# The slowest tests of both passes (ctest's cost data: seconds per test,
# averaged over the runs), to see which long flights dominate the run.
cost="$build/Testing/Temporary/CTestCostData.txt"
if [[ -f "$cost" ]]; then
  echo "== slowest tests (s):"
  awk '$0 == "---" { exit } NF == 3 { printf "%8.1f  %s\n", $3, $1 }' "$cost" | sort -rn | head -10
fi

echo "sanitize.sh: build $((built - start)) s, C++ tests $((pass1 - built)) s," \
     "python tests $((end - pass1)) s, total $((end - start)) s;" \
     "$([[ $status == 0 ]] && echo clean || echo FAILED)"
exit "$status"
