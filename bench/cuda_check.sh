#!/usr/bin/env bash
# The CUDA verification and benchmark in one command, for a machine with an NVIDIA GPU:
#   1. builds the CUDA backend and the tools it needs (Release, the given GPU architecture);
#   2. test_backend_ops: every op, every precision, CUDA against the CPU scalar reference;
#   3. dd-parity --backend cuda (F32) and --backend cuda:bf16 on every fixture in tests/data;
#   4. bench/compare.sh --backend cuda:bf16 (and, with --fp32, --backend cuda) on the full-size
#      random DrivingDepth model: dd-bench and the upstream PyTorch network side by side. The
#      random weights are written as BF16 (--weights f32 for F32): PyTorch loads them as fp32
#      values and autocasts, as the upstream runner does, so both sides use the same numbers.
# Logs go to --logs DIR (default a fresh temporary folder); the last lines are the summary.
#
# usage: bench/cuda_check.sh [--upstream DRIVINGDEPTH_CHECKOUT --da3 DA3_CHECKOUT] [--arch 90]
#                            [--build DIR] [--frames T] [--views V] [--warmup W] [--runs R]
#                            [--fp32] [--weights bf16|f32] [--skip-tests] [--prebuilt] [--logs DIR]
# --prebuilt skips step 1 and uses the binaries already in --build (built elsewhere with the
# same CUDA toolkit, to save time on the GPU machine).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/.." && pwd)
upstream="" da3="" arch=90 build="$repo/build-cuda" frames=4 views=6 warmup=2 runs=5 fp32=0 tests=1 prebuilt=0 logs="" weights=bf16
die() { echo "cuda_check.sh: $*" >&2; exit 2; }
while [ $# -gt 0 ]; do
  case "$1" in
    --upstream) upstream=$2; shift 2 ;;
    --da3) da3=$2; shift 2 ;;
    --arch) arch=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    --frames) frames=$2; shift 2 ;;
    --views) views=$2; shift 2 ;;
    --warmup) warmup=$2; shift 2 ;;
    --runs) runs=$2; shift 2 ;;
    --fp32) fp32=1; shift ;;
    --weights) weights=$2; shift 2 ;;
    --skip-tests) tests=0; shift ;;
    --prebuilt) prebuilt=1; shift ;;
    --logs) logs=$2; shift 2 ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done
case "$weights" in bf16|f32) ;; *) die "--weights must be bf16 or f32, not '$weights'" ;; esac
logs=${logs:-$(mktemp -d "${TMPDIR:-/tmp}/dd-cuda-check.XXXXXX")}
mkdir -p "$logs"
summary="$logs/summary.txt"
: >"$summary"
note() { echo "$*" | tee -a "$summary"; }

note "== GPU: $(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>/dev/null || echo unknown)"
if [ "$prebuilt" = 1 ]; then
  for b in bin/dd-bench bin/dd-convert bin/dd-parity tests/test_backend_ops; do
    [ -x "$build/$b" ] || die "--prebuilt: $build/$b not found"
  done
  note "== prebuilt binaries from $build"
else
  command -v nvcc >/dev/null || die "nvcc not found: the CUDA toolkit is needed to build the backend"
  gen=(); command -v ninja >/dev/null && gen=(-G Ninja)
  t0=$(date +%s)
  cmake -S "$repo" -B "$build" "${gen[@]}" -DCMAKE_BUILD_TYPE=Release -DDD_CUDA=ON \
    -DCMAKE_CUDA_ARCHITECTURES="$arch" -DDD_TEST_TOOL_DEPS=OFF >"$logs/cmake.log" 2>&1 \
    || { tail -30 "$logs/cmake.log"; die "cmake failed (log: $logs/cmake.log)"; }
  cmake --build "$build" -j"$(nproc)" --target dd-bench dd-convert dd-parity test_backend_ops >"$logs/build.log" 2>&1 \
    || { grep -m20 -i "error" "$logs/build.log"; die "build failed (log: $logs/build.log)"; }
  note "== built in $(( $(date +%s) - t0 )) s (sm_$arch)"
fi

status=0
if [ "$tests" = 1 ]; then
  if "$build/tests/test_backend_ops" >"$logs/backend_ops.log" 2>&1; then
    note "test_backend_ops: $(grep -E 'test cases|assertions' "$logs/backend_ops.log" | tr '\n' ' ')"
  else
    status=1; tail -40 "$logs/backend_ops.log"; note "test_backend_ops: FAILED (log: $logs/backend_ops.log)"
  fi
  for fx in "$repo"/tests/data/drivingdepth-tiny "$repo"/tests/data/da3-nested-tiny; do
    for be in cuda cuda:bf16; do
      tol=1e-4; [ "$be" = cuda:bf16 ] && tol=5e-2
      log="$logs/parity-$(basename "$fx")-${be/:/-}.log"
      if "$build/bin/dd-parity" "$fx" --backend "$be" --tol "$tol" >"$log" 2>&1; then r=pass; else r=FAIL; [ "$be" = cuda ] && status=1; fi
      worst=$(awk -F'|' 'NF > 5 && $5 ~ /[0-9]/ {print $5}' "$log" | sort -g | tail -1 | tr -d ' ')
      note "dd-parity $(basename "$fx") --backend $be --tol $tol: $r; worst rel err ${worst:-?}; $(grep 'tensors compared' "$log")"
    done
  done
fi

model="${TMPDIR:-/tmp}/dd-bench-drivingdepth-giant-random-$weights.gguf"
if [ ! -f "$model" ]; then
  t0=$(date +%s)
  "$build/bin/dd-convert" --random --preset drivingdepth-giant-large --type "$weights" --out "$model" >"$logs/convert.log" 2>&1 \
    || { tail "$logs/convert.log"; die "dd-convert --random failed"; }
  note "== random full-size model written in $(( $(date +%s) - t0 )) s: $model"
fi
up=(); [ -n "$upstream" ] && up=(--upstream "$upstream") && [ -n "$da3" ] && up+=(--da3 "$da3")
backends=(cuda:bf16); [ "$fp32" = 1 ] && backends+=(cuda)
for be in "${backends[@]}"; do
  if [ -n "$upstream" ]; then
    "$here/compare.sh" "${up[@]}" --backend "$be" --model "$model" --build "$build" --frames "$frames" \
      --views "$views" --warmup "$warmup" --runs "$runs" --logs "$logs/compare-${be/:/-}" \
      >"$logs/compare-${be/:/-}.txt" 2>"$logs/compare-${be/:/-}.err" || { status=1; tail -20 "$logs/compare-${be/:/-}.err"; }
    grep -E '^(drivingdepth.cpp|PyTorch|ratio)' "$logs/compare-${be/:/-}.txt" | tee -a "$summary" || true
    cp "$logs/compare-${be/:/-}/dd-bench.txt" "$logs/dd-bench-${be/:/-}.txt" 2>/dev/null || true
  else
    "$build/bin/dd-bench" model "$model" --backend "$be" --frames "$frames" --views "$views" \
      --runs $((warmup + runs)) >"$logs/dd-bench-${be/:/-}.txt" 2>"$logs/dd-bench-${be/:/-}.err" || status=1
    grep -E '^wall' "$logs/dd-bench-${be/:/-}.txt" | tee -a "$summary" || true
  fi
done
note "== logs: $logs"
exit $status
