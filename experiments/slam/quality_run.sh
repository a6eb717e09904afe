#!/usr/bin/env bash
# Localization quality along real trajectories (issue 8: the real-data check
# of the paper's claim that the measure predicts loss of tracking).
#
#   experiments/slam/quality_run.sh            # uses build/bin/amloc
#   AMLOC=build-x/bin/amloc experiments/slam/quality_run.sh
#
# For KITTI 00 (first 200 frames) and ECD slider_depth: `amloc slam
# --log-quality --threads 1` (inline mapping: deterministic; each frame is
# scored on the copy of the live map taken after the newest keyframe frame
# before it), then `amloc quality --trajectory` on the snapshots (every 5
# keyframes) and on the final map. Results go to
# notebooks-data/slam/quality-<name>/ and quality_analysis.py writes
# quality-summary.json / quality-summary.md there.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
AMLOC=${AMLOC:-$ROOT/build/bin/amloc}
DATA=${AMLOC_DATASETS:-$ROOT/../shared/datasets}
OUT=${OUT:-$ROOT/notebooks-data/slam}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT

run() {  # name sequence
  local name=$1 seq=$2
  local dst="$OUT/quality-$name" w="$WORK/$name"
  mkdir -p "$dst"
  echo "== $name ($seq)" >&2
  local pin=""
  if command -v taskset >/dev/null; then pin="taskset -c 0"; fi
  $pin "$AMLOC" slam "$DATA/$seq" -o "$w" --threads 1 --snapshot-every 5 --log-quality \
    --json > "$dst/summary.json"
  cp "$w/frames.csv" "$w/quality.csv" "$w/quality.png" "$w/trajectory.txt" "$dst/"
  "$AMLOC" quality --snapshots "$w/snapshots" --trajectory "$w/trajectory.txt" \
    --csv "$dst/quality-snapshots.csv" --plot "$dst/quality-snapshots.png" \
    --summary "$WORK/snap.json" --json > /dev/null
  "$AMLOC" quality "$w/map.amap" --trajectory "$w/trajectory.txt" \
    --csv "$dst/quality-final-map.csv" --plot "$dst/quality-final-map.png" --json > /dev/null
  ls "$w/snapshots" > "$dst/snapshots.txt"
}

run kitti kitti-00-first200
run ecd ecd-slider-depth
/usr/bin/python3 "$ROOT/experiments/slam/quality_analysis.py" "$OUT"
