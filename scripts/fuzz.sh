#!/usr/bin/env bash
# Fuzzes the untrusted-file readers with libFuzzer + ASan + UBSan (Debian's clang): the GGUF reader
# (fuzz_gguf), the safetensors reader (fuzz_safetensors), the LiDAR / depth-map readers
# (fuzz_lidar) and clip.json (fuzz_clip), each for FUZZ_SECONDS (default 60).
# Builds into build-fuzz/; the corpora grow in fuzz-corpus/<target>/ across runs and crashing
# inputs land in build-fuzz/artifacts/.
# Usage: scripts/fuzz.sh                         fuzz every target in FUZZ_TARGETS (default "gguf safetensors lidar clip")
#        FUZZ_TARGETS=lidar scripts/fuzz.sh      fuzz one target
#        FUZZ_TARGET=lidar scripts/fuzz.sh FILE...  rerun one target (default gguf) on saved inputs
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=${FUZZ_SECONDS:-60}
cxx=${FUZZ_CXX:-clang++}
out=build-fuzz
if ! command -v "$cxx" >/dev/null; then
  echo "fuzz: $cxx not found. Run: sudo apt-get install -y clang" >&2
  exit 1
fi

# Only the sources each reader needs, so the fuzzers build in seconds and stay independent of
# the rest of ddcore.
gguf_srcs=(ddcore/tensor/error.cpp ddcore/tensor/dtype.cpp ddcore/tensor/gguf_reader.cpp)
safetensors_srcs=(ddcore/tensor/error.cpp ddcore/tensor/dtype.cpp ddcore/tensor/mapped_file.cpp
                  ddcore/tensor/quant.cpp ddcore/tensor/quant_k.cpp ddcore/tensor/safetensors.cpp)
lidar_srcs=(ddcore/tensor/error.cpp ddcore/pipeline/file_util.cpp ddcore/pipeline/image_io.cpp
            ddcore/pipeline/lidar_io.cpp)
clip_srcs=("${lidar_srcs[@]}" ddcore/pipeline/clip_json.cpp ddcore/pipeline/geometry.cpp
           ddcore/pipeline/image_write.cpp ddcore/pipeline/atomic_file.cpp)
flags=(-std=c++17 -g -O1 -Iddcore -Itests -Wall -Wextra)
mkdir -p "$out/artifacts"

stale() {  # stale OUT DEP...: true if OUT is missing or older than any DEP
  local o=$1; shift
  [ -f "$o" ] || return 0
  for d in "$@"; do [ "$d" -nt "$o" ] && return 0; done
  return 1
}
build() {  # build OUT SANITIZE SRC...
  local o=$1 san=$2; shift 2
  if stale "$o" "$@" ddcore/tensor/*.h ddcore/pipeline/*.h "$0"; then
    echo "fuzz: building $o" >&2
    if [ "$san" = yes ]; then
      "$cxx" "${flags[@]}" -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined "$@" -o "$o"
    else
      "$cxx" "${flags[@]}" "$@" -o "$o"
    fi
  fi
}

build_target() {
  case "$1" in
    gguf)
      build "$out/fuzz_gguf" yes "${gguf_srcs[@]}" tests/fuzz/fuzz_gguf.cpp
      build "$out/make_gguf_seeds" no "${gguf_srcs[@]}" ddcore/tensor/gguf_writer.cpp tests/fuzz/make_gguf_seeds.cpp ;;
    safetensors)
      build "$out/fuzz_safetensors" yes "${safetensors_srcs[@]}" tests/fuzz/fuzz_safetensors.cpp
      build "$out/make_safetensors_seeds" no tests/fuzz/make_safetensors_seeds.cpp ;;
    lidar)
      build "$out/fuzz_lidar" yes "${lidar_srcs[@]}" tests/fuzz/fuzz_lidar.cpp
      build "$out/make_lidar_seeds" no tests/fuzz/make_lidar_seeds.cpp ;;
    clip)
      build "$out/fuzz_clip" yes "${clip_srcs[@]}" tests/fuzz/fuzz_clip.cpp
      build "$out/make_clip_seeds" no tests/fuzz/make_clip_seeds.cpp ;;
    *) echo "fuzz: unknown target $1 (gguf, safetensors, lidar, clip)" >&2; exit 1 ;;
  esac
}

if [ $# -gt 0 ]; then
  target=${FUZZ_TARGET:-gguf}
  build_target "$target"
  exec "$out/fuzz_$target" "$@"
fi

for target in ${FUZZ_TARGETS:-gguf safetensors lidar clip}; do
  build_target "$target"
  seeds="$out/seeds/$target" corpus="fuzz-corpus/$target"
  mkdir -p "$seeds" "$corpus"
  "$out/make_${target}_seeds" "$seeds"
  dict=()
  [ -f "tests/fuzz/$target.dict" ] && dict=(-dict="tests/fuzz/$target.dict")
  echo "fuzz: $target for ${seconds}s (corpus $corpus, seeds $seeds)" >&2
  "$out/fuzz_$target" -max_total_time="$seconds" -max_len=16384 -timeout=10 -rss_limit_mb=2048 \
    "${dict[@]}" -artifact_prefix="$out/artifacts/$target-" -print_final_stats=1 "$corpus" "$seeds"
done
