#!/usr/bin/env bash
# `make run`: dd-run on the demo clip that the build generates with dd-synth (BUILD/demo/), with
# a real model from gguf-weights/ when there is one, else the small random-weight model the
# build converts from the test fixture (BUILD/gguf/drivingdepth-tiny-f32.gguf, 70x42 input).
set -euo pipefail
BUILD=${1:-build}
CLIP="$BUILD/demo/clip.json"
OUT="$BUILD/demo-out"

for f in "$BUILD/bin/dd-run" "$CLIP"; do
  if [ ! -e "$f" ]; then
    echo "make run: $f is missing; build first ('make', or cmake --build $BUILD)." >&2
    exit 1
  fi
done

# A real model: the same choice as dd-run's default (DrivingDepth files first, then the largest).
real=""
if compgen -G "gguf-weights/*.gguf" > /dev/null; then
  real=$( { ls -S gguf-weights/*.gguf | grep -i drivingdepth; ls -S gguf-weights/*.gguf; } | head -n 1) || true
fi
if [ -n "$real" ]; then
  MODEL="$real"
  echo "make run: model $MODEL (from gguf-weights/; on a CPU a full-size model takes minutes)"
else
  MODEL="$BUILD/gguf/drivingdepth-tiny-f32.gguf"
  if [ ! -f "$MODEL" ]; then
    echo "make run: $MODEL is missing (it is built with the tests: DD_TESTS=ON)." >&2
    exit 1
  fi
  echo "make run: model $MODEL"
  echo "  NOTE: this bundled model has RANDOM weights (a test fixture, 70x42 input): it shows the"
  echo "  pipeline working end to end, but its depth is not meaningful. Real weights and how to"
  echo "  convert them: gguf-weights/README.md (put the .gguf in gguf-weights/ and make run uses it)."
fi
echo "make run: clip $CLIP (synthetic street from dd-synth: 4 frames x 6 cameras + LiDAR, exact ground truth)"

"$BUILD/bin/dd-run" "$CLIP" --model "$MODEL" --out "$OUT"

echo
echo "make run: outputs in $OUT/"
echo "  depth/CAM_*/<frame>.npy|.png   metric depth (npy: metres; png: uint16 centimetres)"
echo "  depth_vis/, pix_scale_vis/     coloured depth and pixel-scale maps;  sky_mask/, confidence/"
echo "  points.ply, lidar.ply          the depth and the LiDAR as point clouds;  summary.json  timings, metrics"
# Ground truth at the model's input size, if the build made one (70x42: the tiny model's).
size=$(sed -n 's/^ *"width": *\([0-9]*\).*/\1/p' "$OUT/summary.json" | head -n 1)x$(sed -n 's/^ *"height": *\([0-9]*\).*/\1/p' "$OUT/summary.json" | head -n 1)
if [ -d "$BUILD/demo/gt_depth_$size" ] && [ -x "$BUILD/bin/dd-eval" ]; then
  echo "  score against the exact ground truth: $BUILD/bin/dd-eval $OUT/depth $BUILD/demo/gt_depth_$size"
fi
