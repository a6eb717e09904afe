#!/usr/bin/env bash
# Builds the libFuzzer harnesses (clang++, ASan + UBSan, coverage) into
# build-fuzz/ and runs each for a given number of seconds, starting from seed
# corpora generated from small synthetic maps.
#
#   scripts/fuzz.sh [SECONDS_PER_HARNESS] [HARNESS ...]
#   scripts/fuzz.sh 600                       # all nine, 10 minutes each
#   scripts/fuzz.sh 60 native colmap_text     # two of them, 1 minute each
#
# Harnesses: native, colmap_text, colmap_bin, bal (the map readers), poses,
# world, octomap, mavlink, tello (the flight's inputs and its OctoMap).
# Corpora persist in build-fuzz/corpus/<harness>/, crashes land in
# build-fuzz/artifacts/, logs in
# build-fuzz/fuzz_<harness>.log. A unit takes about a millisecond; the
# per-unit timeout is a generous 60 s because the machine may be shared (a
# 10 s timeout fired once under a load average of 21 on an input that runs in
# 0.1 s). Environment: AMLOC_FUZZ_BUILD (build dir),
# AMLOC_FUZZ_SOURCE (source dir, default the repository), AMLOC_FUZZ_JOBS
# (build parallelism, default 2). Exit status: non-zero if any harness found
# a crash.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
SRC=${AMLOC_FUZZ_SOURCE:-$ROOT}
BUILD=${AMLOC_FUZZ_BUILD:-$ROOT/build-fuzz}
SECONDS_PER=${1:-60}
shift || true
HARNESSES=("$@")
if [ ${#HARNESSES[@]} -eq 0 ]; then
  HARNESSES=(native colmap_text colmap_bin bal poses world octomap mavlink tello)
fi

mkdir -p "$BUILD"
cmake -S "$SRC" -B "$BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
  -DAMLOC_FUZZ=ON -DAMLOC_BUILD_TESTS=OFF -DAMLOC_BUILD_BENCHMARKS=OFF >"$BUILD/configure.log" 2>&1 \
  || { cat "$BUILD/configure.log"; exit 1; }
targets=(fuzz_seeds)
for h in "${HARNESSES[@]}"; do targets+=("fuzz_$h"); done
cmake --build "$BUILD" -j"${AMLOC_FUZZ_JOBS:-2}" --target "${targets[@]}"
"$BUILD/bin/fuzz_seeds" "$BUILD/seeds" "$SRC/datasets/worlds"

status=0
mkdir -p "$BUILD/artifacts"
for h in "${HARNESSES[@]}"; do
  mkdir -p "$BUILD/corpus/$h"
  echo "== fuzz_$h for ${SECONDS_PER}s"
  if ! "$BUILD/bin/fuzz_$h" -max_total_time="$SECONDS_PER" -max_len=65536 -timeout=60 \
      -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$BUILD/artifacts/$h-" \
      "$BUILD/corpus/$h" "$BUILD/seeds/$h" >"$BUILD/fuzz_$h.log" 2>&1; then
    echo "fuzz_$h: FAILED (see $BUILD/fuzz_$h.log and $BUILD/artifacts/)"
    status=1
  fi
  grep -E "^(#[0-9]+.*(DONE|pulse)|stat::number_of_executed_units|stat::average_exec_per_sec|stat::peak_rss_mb)" \
    "$BUILD/fuzz_$h.log" | tail -4 || true
done
exit $status
