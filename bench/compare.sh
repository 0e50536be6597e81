#!/usr/bin/env bash
# One command for the side-by-side benchmark: runs `dd-bench model` and bench/pytorch_bench.py
# (the upstream PyTorch network) on the same random weights, clip shape, device and thread count,
# and prints both times per forward and their ratio. See bench/README.md.
#   --backend cpu (default): both in fp32 on the CPU; --backend cpu:bf16: ours with the matmuls
#   on bf16 operands, PyTorch under torch.autocast("cpu", bfloat16) (which also runs its convs
#   and attention in bf16: the nearest counterpart, not the same arithmetic).
#   --backend cuda:bf16: ours in bf16 on the GPU, PyTorch under the upstream runner's bf16
#   autocast; --backend cuda (= cuda:f32): both in fp32 on the GPU.
#
# usage: bench/compare.sh --upstream DRIVINGDEPTH_CHECKOUT [--da3 DA3_CHECKOUT] [--model F.gguf]
#                         [--backend cpu|cpu:bf16|cuda|cuda:bf16] [--frames T] [--views V] [--threads N]
#                         [--warmup W] [--runs R] [--build DIR] [--python PY] [--logs DIR]
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/.." && pwd)
upstream="" da3="" model="${DD_BENCH_MODEL:-}" backend=cpu frames=1 views=6 threads=$(nproc) warmup=1 runs=1
build="$repo/build" python=${PYTHON:-python3} logs=""

die() { echo "compare.sh: $*" >&2; exit 2; }
while [ $# -gt 0 ]; do
  case "$1" in
    --upstream) upstream=$2; shift 2 ;;
    --da3) da3=$2; shift 2 ;;
    --model) model=$2; shift 2 ;;
    --backend) backend=$2; shift 2 ;;
    --frames) frames=$2; shift 2 ;;
    --views) views=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --warmup) warmup=$2; shift 2 ;;
    --runs) runs=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    --python) python=$2; shift 2 ;;
    --logs) logs=$2; shift 2 ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done
[ -n "$upstream" ] || die "--upstream PATH is required: a checkout of the upstream DrivingDepth code (bench/README.md)"
for v in frames views threads runs; do
  [[ ${!v} =~ ^[1-9][0-9]*$ ]] || die "--$v must be a positive integer, not '${!v}'"
done
[[ $warmup =~ ^[0-9]+$ ]] || die "--warmup must be a non-negative integer, not '$warmup'"
case "$backend" in
  cpu) pt_device=(--device cpu --precision fp32) precision=fp32 ;;
  cpu:bf16) pt_device=(--device cpu --precision bf16) precision=bf16 ;;
  cuda|cuda:f32) pt_device=(--device cuda --precision fp32) precision=fp32 ;;
  cuda:bf16) pt_device=(--device cuda --precision bf16) precision=bf16 ;;
  *) die "--backend must be cpu, cpu:bf16, cuda, cuda:f32 or cuda:bf16, not '$backend' (upstream has no f16 mode)" ;;
esac
ddbench="$build/bin/dd-bench" ddconvert="$build/bin/dd-convert"
[ -x "$ddbench" ] || die "$ddbench not found: build it first (cmake --build $build --target dd-bench dd-convert)"
logs=${logs:-$(mktemp -d "${TMPDIR:-/tmp}/dd-compare.XXXXXX")}
mkdir -p "$logs"

# The shared weights: a full-size DrivingDepth model with random values, in F32 (PyTorch runs fp32).
if [ -z "$model" ]; then
  model="${TMPDIR:-/tmp}/dd-bench-drivingdepth-giant-random-f32.gguf"
  if [ ! -f "$model" ]; then
    [ -x "$ddconvert" ] || die "$ddconvert not found: build it first"
    echo "== writing random weights: $model (7.2 GB)" >&2
    "$ddconvert" --random --preset drivingdepth-giant-large --type f32 --out "$model" >&2
  fi
fi
[ -f "$model" ] || die "$model: no such file"

export OMP_NUM_THREADS=$threads
total=$((warmup + runs))

echo "== drivingdepth.cpp: dd-bench model --backend $backend, $frames x $views, $threads threads, $warmup warm-up + $runs timed (load average $(cut -d' ' -f1-3 /proc/loadavg))" >&2
# (bash's `time` gives the process's CPU seconds, load and warm-up included: a rough check of
# how much CPU the run got on a busy machine)
TIMEFORMAT='%U %S'
if ! { time "$ddbench" model "$model" --backend "$backend" --frames "$frames" --views "$views" --threads "$threads" --runs "$total" \
         >"$logs/dd-bench.txt" 2>"$logs/dd-bench.err"; } 2>"$logs/dd-bench.cputime"; then
  cat "$logs/dd-bench.err" >&2; die "dd-bench failed"
fi
cat "$logs/dd-bench.txt" >&2
cut -d' ' -f1 /proc/loadavg >"$logs/loadavg-after"

echo "== PyTorch: bench/pytorch_bench.py, same weights, clip and threads (load average $(cut -d' ' -f1-3 /proc/loadavg))" >&2
da3_arg=()
[ -n "$da3" ] && da3_arg=(--da3 "$da3")
"$python" "$here/pytorch_bench.py" --upstream "$upstream" "${da3_arg[@]}" --model "$model" \
  --frames "$frames" --views "$views" --threads "$threads" --warmup "$warmup" --runs "$runs" \
  "${pt_device[@]}" --json "$logs/pytorch.json" >"$logs/pytorch.out" 2>"$logs/pytorch.err" \
  || { cat "$logs/pytorch.err" >&2; die "pytorch_bench.py failed"; }
grep -v '^\[INFO' "$logs/pytorch.err" >&2 || true

"$python" - "$logs" "$warmup" "$model" "$backend" "$precision" <<'EOF'
import json, re, statistics, sys, os
logs, warmup, model, backend, precision = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5]
err = open(os.path.join(logs, "dd-bench.err")).read()
txt = open(os.path.join(logs, "dd-bench.txt")).read()
ours_runs = [float(x) for x in re.findall(r"run \d+: ([0-9.]+) s", err)][warmup:]
if not ours_runs:
    sys.exit("compare.sh: no timed run in dd-bench's output")
ours = statistics.median(ours_runs)
head = txt.splitlines()[0]
isa = re.search(r"isa (\S+)", head)
rss = re.search(r"peak RSS ([0-9.]+) GB", txt)
pt = json.load(open(os.path.join(logs, "pytorch.json")))
theirs = pt["forward_s"]
cpu = pt["cpu"]
load_after = open(os.path.join(logs, "loadavg-after")).read().strip()
dev = pt["device"]
print(f"machine: {cpu}, {os.cpu_count()} logical CPUs visible" + (f", GPU {dev}" if dev != "cpu" else "") +
      f"; {pt['threads']} threads on both sides; "
      f"1-min load average after the PyTorch runs {pt['runs'][-1]['loadavg_1min_after']:.1f}, after dd-bench {load_after}")
print(f"clip: {pt['frames']} frame(s) x {pt['views']} views at {pt['width']}x{pt['height']}, "
      f"weights {model} (random, {pt['parameters']:,} parameters), {precision} compute")
dev_mem = re.search(r"device memory in use after the run: ([0-9.]+) GB", txt)
mem = f"peak device memory {dev_mem.group(1)} GB" if dev_mem else f"peak RSS {rss.group(1) if rss else '?'} GB"
print(f"drivingdepth.cpp  dd-bench model --backend {backend} ({isa.group(1) if isa else '?'}): {ours:.3f} s per forward"
      f"  (timed runs {', '.join('%.3f' % x for x in ours_runs)}; {mem})")
pt_runs = ", ".join("%.3f" % r["wall_s"] for r in pt["runs"])
pt_mem = (f"peak device memory {pt['peak_device_gb']:.2f} GB" if pt.get("peak_device_gb")
          else f"peak RSS {pt['peak_rss_gb']:.2f} GB")
print(f"PyTorch {pt['torch']} {pt['dtype']} upstream network:  {theirs:.3f} s per forward"
      f"  (timed runs {pt_runs}; {pt_mem})")
u, sy = (float(x) for x in open(os.path.join(logs, "dd-bench.cputime")).read().split()[:2])
computes = warmup + len(ours_runs) + (1 if warmup + len(ours_runs) > 1 else 0)  # + dd-bench's profiled run
ours_cpu = (u + sy) / computes
pt_cpu = statistics.median(r["cpu_s"] for r in pt["runs"])
print(f"CPU seconds per forward (all threads): drivingdepth.cpp ~{ours_cpu:.1f} (process total / forwards, "
      f"load included), PyTorch {pt_cpu:.1f}")
ratio = theirs / ours
print(f"ratio PyTorch / drivingdepth.cpp = {ratio:.2f}  "
      f"({'drivingdepth.cpp faster' if ratio > 1 else 'PyTorch faster'})")
summary = {"machine": cpu, "device": dev, "backend": backend, "precision": precision, "threads": pt["threads"], "frames": pt["frames"], "views": pt["views"],
           "width": pt["width"], "height": pt["height"], "drivingdepth_cpp_s": ours,
           "drivingdepth_cpp_runs_s": ours_runs, "pytorch_s": theirs,
           "pytorch_runs_s": [r["wall_s"] for r in pt["runs"]], "torch": pt["torch"],
           "ratio_pytorch_over_ours": ratio, "pytorch_cpu_s": [r["cpu_s"] for r in pt["runs"]],
           "drivingdepth_cpp_cpu_s_approx": ours_cpu,
           "loadavg_after": {"pytorch": pt["runs"][-1]["loadavg_1min_after"], "drivingdepth_cpp": float(load_after)},
           "logs": logs}
with open(os.path.join(logs, "summary.json"), "w") as f:
    json.dump(summary, f, indent=1)
print("summary: " + json.dumps(summary))
EOF
