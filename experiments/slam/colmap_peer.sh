#!/usr/bin/env bash
# COLMAP (Debian's colmap 3.8, CPU) on the same frames as `amloc slam`, as a
# peer for accuracy and time: feature extraction (SIFT, one shared camera with
# the dataset's intrinsics), sequential matching, incremental mapper. The
# largest model is turned into a TUM trajectory (colmap_to_tum.py) and scored
# with `amloc slam-eval` (Sim(3)).
#
#   experiments/slam/colmap_peer.sh ecd-slider-depth groundtruth.txt OPENCV \
#       "335.419462958,335.352935612,129.924663379,99.1864303447,-0.138592767408,0.0933736664192,-0.000335586987532,0.000173720158228"
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
AMLOC=${AMLOC:-$ROOT/build/bin/amloc}
DATA=${AMLOC_DATASETS:-$ROOT/../shared/datasets}
OUT=${OUT:-$ROOT/notebooks-data/slam}
seq=$1 gt=$2 model=$3 params=$4
images=${IMAGES:-images}
name=${NAME:-colmap-$seq}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
dst="$OUT/$name"
mkdir -p "$dst"
start=$(date +%s.%N)
colmap feature_extractor --database_path "$WORK/db.db" --image_path "$DATA/$seq/$images" \
  --ImageReader.single_camera 1 --ImageReader.camera_model "$model" \
  --ImageReader.camera_params "$params" --SiftExtraction.use_gpu 0 \
  --SiftExtraction.num_threads 1 > "$WORK/log.txt" 2>&1
t1=$(date +%s.%N)
colmap sequential_matcher --database_path "$WORK/db.db" --SiftMatching.use_gpu 0 \
  --SiftMatching.num_threads 1 >> "$WORK/log.txt" 2>&1
t2=$(date +%s.%N)
mkdir -p "$WORK/sparse"
colmap mapper --database_path "$WORK/db.db" --image_path "$DATA/$seq/$images" \
  --output_path "$WORK/sparse" --Mapper.num_threads 1 --Mapper.ba_refine_focal_length 0 \
  --Mapper.ba_refine_extra_params 0 >> "$WORK/log.txt" 2>&1
t3=$(date +%s.%N)
# The largest sub-model.
best=""; best_n=0
for m in "$WORK"/sparse/*/; do
  colmap model_converter --input_path "$m" --output_path "$m" --output_type TXT >> "$WORK/log.txt" 2>&1
  n=$(grep -vc '^#' "$m/images.txt" || true)
  if [ "$n" -gt "$best_n" ]; then best=$m; best_n=$n; fi
done
/usr/bin/python3 "$ROOT/experiments/slam/colmap_to_tum.py" "$best/images.txt" \
  "$DATA/$seq/${LIST:-rgb.txt}" "$dst/trajectory.txt"
"$AMLOC" slam-eval "$dst/trajectory.txt" "$DATA/$seq/$gt" --alignment sim3 --json \
  --plot "$dst/ate.png" > "$dst/eval.json"
/usr/bin/python3 - "$dst" "$start" "$t1" "$t2" "$t3" "$best" <<'PY'
import json, sys, os
dst, s, a, b, c, model = sys.argv[1:]
s, a, b, c = map(float, (s, a, b, c))
pts = sum(1 for l in open(os.path.join(model, "points3D.txt")) if not l.startswith("#"))
imgs = sum(1 for l in open(os.path.join(model, "images.txt")) if not l.startswith("#")) // 2
json.dump({"extract_s": a - s, "match_s": b - a, "mapper_s": c - b, "total_s": c - s,
           "registered_images": imgs, "points": pts}, open(os.path.join(dst, "colmap.json"), "w"), indent=2)
PY
cat "$dst/colmap.json" "$dst/eval.json"
