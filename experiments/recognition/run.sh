#!/usr/bin/env bash
# Reproduces notebooks-data/recognition/ with one command: the recognition
# probability curves of paper Fig. 7 for three feature pipelines (PTAM-like,
# ORB, SIFT), the fitted models and the plots.
#
#   experiments/recognition/run.sh            # uses build/bin/amloc
#   AMLOC=build-x/bin/amloc OUT=/tmp/rec experiments/recognition/run.sh
#
# Planar-target protocol on 3 embedded procedural textures x 2 noise seeds,
# plus (when ../shared/datasets/oxford-affine exists) the six Oxford img1
# photos as textures (1 seed each) and the real-image protocol on the six
# Oxford sequences with their ground-truth homographies. Without the shared
# data it runs on the procedural textures only.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
AMLOC="${AMLOC:-$ROOT/build/bin/amloc}"
OUT="${OUT:-$ROOT/notebooks-data/recognition}"
DATA="${AMLOC_DATASETS:-$ROOT/../shared/datasets}"
OXFORD="$DATA/oxford-affine"
PIPELINES="ptam,orb,sift"
mkdir -p "$OUT"

# Definition (all other parameters are the defaults documented in
# docs/recognition.md): camera 640x360, f = 560 px; target 1 m x 0.5 m;
# reference view fronto-parallel at 2 m; arc radius 2 m, -80..80 deg step 5;
# closer down to s = 0.1, away up to s = 4, 6 samples per octave; noise 2.
"$AMLOC" recognition measure --procedural 3 --seeds 2 --pipelines "$PIPELINES" \
    -o "$OUT/measurements_procedural.csv" --json > "$OUT/measure_procedural.json"
inputs=("$OUT/measurements_procedural.csv")

if [ -d "$OXFORD" ]; then
  photo_args=()
  for seq in graf boat bikes leuven trees ubc; do
    [ -f "$OXFORD/$seq/img1.png" ] && photo_args+=(--texture "$OXFORD/$seq/img1.png" --real "$OXFORD/$seq")
  done
  "$AMLOC" recognition measure "${photo_args[@]}" --seeds 1 --pipelines "$PIPELINES" \
      -o "$OUT/measurements_oxford.csv" --json > "$OUT/measure_oxford.json"
  inputs+=("$OUT/measurements_oxford.csv")
else
  echo "note: $OXFORD not found; procedural textures only" >&2
  rm -f "$OUT/measurements_oxford.csv" "$OUT/measure_oxford.json"
fi

for p in ptam orb sift; do
  "$AMLOC" recognition fit "${inputs[@]}" --pipeline "$p" -o "$OUT/model_$p.json" \
      --json > "$OUT/fit_$p.json"
done

/usr/bin/python3 "$ROOT/experiments/recognition/plot.py" "$OUT"
echo "wrote $OUT"
