#!/usr/bin/env bash
# `make run`: the main job. Until the demo clip exists (see the issues), say so plainly.
set -euo pipefail
BUILD=${1:-build}
if [ -x "$BUILD/bin/dd-run" ] && [ -f examples/clips/demo/clip.json ]; then
  exec "$BUILD/bin/dd-run" examples/clips/demo/clip.json --out "$BUILD/demo-out"
fi
echo "make run: the demo clip and dd-run are not built yet; 'make test' runs everything that exists."
echo "Available now: $BUILD/bin/dd-bench ops (kernel throughput), $BUILD/bin/dd-parity FIXTURE_DIR."
