#!/usr/bin/env bash
# Fuzzes the untrusted-file readers with libFuzzer + ASan + UBSan (Debian's clang): the GGUF reader
# (fuzz_gguf), the safetensors reader (fuzz_safetensors), the LiDAR / depth-map readers
# (fuzz_lidar), the image readers (fuzz_image) and clip.json (fuzz_clip), each for FUZZ_SECONDS
# (default 60).
# Builds into $FUZZ_OUT (default build-fuzz/); the corpora grow in fuzz-corpus/<target>/ across
# runs and crashing inputs land in build-fuzz/artifacts/.
# Usage: scripts/fuzz.sh                         fuzz every target in FUZZ_TARGETS (default "gguf safetensors lidar image clip")
#        FUZZ_TARGETS=lidar scripts/fuzz.sh      fuzz one target
#        FUZZ_TARGET=lidar scripts/fuzz.sh FILE...  rerun one target (default gguf) on saved inputs
#        scripts/fuzz.sh --check                 no libFuzzer: build every target with
#                                                tests/fuzz/replay_main.cpp under ASan + UBSan
#                                                ($FUZZ_CXX, default c++) and replay its seeds and
#                                                saved corpus (a CTest runs this)
set -euo pipefail
cd "$(dirname "$0")/.."

mode=fuzz
if [ "${1:-}" = --check ]; then mode=check; shift; fi
seconds=${FUZZ_SECONDS:-60}
out=${FUZZ_OUT:-build-fuzz}
if [ $mode = check ]; then cxx=${FUZZ_CXX:-c++}; else cxx=${FUZZ_CXX:-clang++}; fi
if ! command -v "$cxx" >/dev/null; then
  echo "fuzz: $cxx not found. Run: sudo apt-get install -y clang" >&2
  exit 1
fi

# Only the sources each reader needs, so the fuzzers build in seconds and stay independent of
# the rest of ddcore.
gguf_srcs=(ddcore/tensor/error.cpp ddcore/tensor/dtype.cpp ddcore/tensor/mapped_file.cpp ddcore/tensor/gguf_reader.cpp)
safetensors_srcs=(ddcore/tensor/error.cpp ddcore/tensor/dtype.cpp ddcore/tensor/mapped_file.cpp
                  ddcore/tensor/quant.cpp ddcore/tensor/quant_k.cpp ddcore/tensor/safetensors.cpp)
image_srcs=(ddcore/tensor/error.cpp ddcore/pipeline/file_util.cpp ddcore/pipeline/image_io.cpp
            ddcore/pipeline/image_prescan.cpp ddcore/pipeline/deflate_check.cpp)
lidar_srcs=("${image_srcs[@]}" ddcore/pipeline/lidar_io.cpp)
clip_srcs=("${lidar_srcs[@]}" ddcore/pipeline/clip_json.cpp ddcore/pipeline/geometry.cpp
           ddcore/pipeline/image_write.cpp ddcore/pipeline/atomic_file.cpp ddcore/tensor/file_target.cpp)
# What each seed writer needs beyond its own file.
gguf_seed_srcs=("${gguf_srcs[@]}" ddcore/tensor/gguf_writer.cpp ddcore/tensor/file_target.cpp)
image_seed_srcs=(ddcore/tensor/error.cpp ddcore/pipeline/image_write.cpp ddcore/pipeline/atomic_file.cpp
                 ddcore/tensor/file_target.cpp)
safetensors_seed_srcs=() lidar_seed_srcs=() clip_seed_srcs=()
flags=(-std=c++17 -g -O1 -Iddcore -Itests -Wall -Wextra -Wno-unknown-pragmas)  # serial: no OpenMP
sanitize=(-fsanitize=address,undefined -fno-sanitize-recover=undefined)
# stb_image (compiled into image_io.cpp) calls memcpy(NULL, p, 0) for a PNG with an empty IDAT
# chunk: undefined by the letter of the C standard, harmless in every libc. The targets that
# decode images leave that check out so the fuzzer can get past it.
# It also sums a hostile JPEG's DC differences in int unchecked (fixed in stb 2.28); like
# CMakeLists.txt, these targets build with -fwrapv, which defines that overflow as wrap-around,
# and so leave out the signed-overflow check.
lidar_flags=(-fno-sanitize=nonnull-attribute -fwrapv -fno-sanitize=signed-integer-overflow)
image_flags=("${lidar_flags[@]}") clip_flags=("${lidar_flags[@]}")
gguf_flags=() safetensors_flags=()
mkdir -p "$out/artifacts"

stale() {  # stale OUT DEP...: true if OUT is missing or older than any DEP
  local o=$1; shift
  [ -f "$o" ] || return 0
  for d in "$@"; do [ "$d" -nt "$o" ] && return 0; done
  return 1
}
build() {  # build OUT KIND TARGET SRC...; KIND: fuzz (libFuzzer), check (replay driver), plain (seed writers)
  local o=$1 kind=$2 target_flags="${3}_flags[@]"; shift 3
  local extra=()
  case $kind in
    fuzz) extra=(-fsanitize=fuzzer "${sanitize[@]}" ${!target_flags+"${!target_flags}"}) ;;
    check) extra=("${sanitize[@]}" ${!target_flags+"${!target_flags}"} tests/fuzz/replay_main.cpp) ;;
  esac
  if stale "$o" "$@" ddcore/tensor/*.h ddcore/pipeline/*.h tests/*.h tests/fuzz/*.h tests/fuzz/replay_main.cpp "$0"; then
    echo "fuzz: building $o" >&2
    "$cxx" "${flags[@]}" ${extra[@]+"${extra[@]}"} "$@" -o "$o"
  fi
}

build_target() {  # the harness ($out/fuzz_T or $out/check_T) and the seed writer of target T
  local t=$1
  case "$t" in
    gguf|safetensors|lidar|image|clip) ;;
    *) echo "fuzz: unknown target $t (gguf, safetensors, lidar, image, clip)" >&2; exit 1 ;;
  esac
  local srcs="${t}_srcs[@]" seed_srcs="${t}_seed_srcs[@]"
  build "$out/${mode}_$t" $mode "$t" "${!srcs}" "tests/fuzz/fuzz_$t.cpp"
  build "$out/make_${t}_seeds" plain "$t" ${!seed_srcs+"${!seed_srcs}"} "tests/fuzz/make_${t}_seeds.cpp"
}

if [ $# -gt 0 ]; then
  target=${FUZZ_TARGET:-gguf}
  build_target "$target"
  exec "$out/${mode}_$target" "$@"
fi

for target in ${FUZZ_TARGETS:-gguf safetensors lidar image clip}; do
  build_target "$target"
  seeds="$out/seeds/$target" corpus="fuzz-corpus/$target"
  rm -rf "$seeds"  # written afresh: a seed the writer no longer makes must not linger
  mkdir -p "$seeds" "$corpus"
  "$out/make_${target}_seeds" "$seeds"
  if [ $mode = check ]; then
    echo "fuzz: $target: replaying $seeds and $corpus" >&2
    "$out/check_$target" "$seeds" "$corpus"
    continue
  fi
  dict=()
  [ -f "tests/fuzz/$target.dict" ] && dict=(-dict="tests/fuzz/$target.dict")
  echo "fuzz: $target for ${seconds}s (corpus $corpus, seeds $seeds)" >&2
  "$out/fuzz_$target" -max_total_time="$seconds" -max_len=16384 -timeout=10 -rss_limit_mb=2048 \
    ${dict[@]+"${dict[@]}"} -artifact_prefix="$out/artifacts/$target-" -print_final_stats=1 "$corpus" "$seeds"
done
