#!/usr/bin/env bash
# SLAM front-end evaluation on the shared real sequences (issue 8).
#
#   experiments/slam/run.sh            # uses build/bin/amloc
#   AMLOC=build-x/bin/amloc experiments/slam/run.sh
#
# For each sequence: `amloc slam` pinned to one core (taskset -c 0, --threads 1:
# mapping inline, so the per-frame tracking time is what one core pays), then
# `amloc slam-eval` against the ground truth (Sim(3), monocular). KITTI is run
# a second time with the mapping thread (--threads 2) for the tracking-thread
# timing with local BA off the tracking thread. Results (summary.json,
# eval.json, frames.csv, trajectory.txt, ate.png) go to notebooks-data/slam/,
# and collect.py writes results.md / results.json there.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
AMLOC=${AMLOC:-$ROOT/build/bin/amloc}
DATA=${AMLOC_DATASETS:-$ROOT/../shared/datasets}
OUT=${OUT:-$ROOT/notebooks-data/slam}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
mkdir -p "$OUT"

run() {  # name sequence groundtruth threads
  local name=$1 seq=$2 gt=$3 threads=$4
  local dst="$OUT/$name"
  mkdir -p "$dst"
  echo "== $name ($seq, --threads $threads)" >&2
  local pin=""
  if [ "$threads" = 1 ] && command -v taskset >/dev/null; then pin="taskset -c 0"; fi
  $pin "$AMLOC" slam "$DATA/$seq" -o "$WORK/$name" --threads "$threads" --snapshot-every 10 \
    --json > "$dst/summary.json"
  cp "$WORK/$name/frames.csv" "$dst/"
  if [ -f "$WORK/$name/trajectory.txt" ]; then
    cp "$WORK/$name/trajectory.txt" "$dst/"
    ls "$WORK/$name/snapshots" > "$dst/snapshots.txt"
    if [ -n "$gt" ]; then
      "$AMLOC" slam-eval "$dst/trajectory.txt" "$DATA/$seq/$gt" --json --plot "$dst/ate.png" \
        > "$dst/eval.json"
    fi
  else
    rm -f "$dst/trajectory.txt" "$dst/eval.json" "$dst/ate.png" "$dst/snapshots.txt"
  fi
}

run kitti kitti-00-first200 groundtruth_tum.txt 1
run kitti-mapping-thread kitti-00-first200 groundtruth_tum.txt 2
run ecd ecd-slider-depth groundtruth.txt 1
run euroc euroc-v1-01-micro "" 1
/usr/bin/python3 "$ROOT/experiments/slam/collect.py" "$OUT"
