#!/usr/bin/env bash
# Fuzzes the GGUF reader with libFuzzer + ASan + UBSan (Debian's clang), for FUZZ_SECONDS
# (default 60). Builds into build-fuzz/; the corpus grows in fuzz-corpus/gguf/ across runs and
# crashing inputs land in build-fuzz/artifacts/.
# Usage: scripts/fuzz.sh            fuzz for FUZZ_SECONDS
#        scripts/fuzz.sh FILE...    rerun the fuzz target on saved inputs (reproduce a crash)
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=${FUZZ_SECONDS:-60}
cxx=${FUZZ_CXX:-clang++}
out=build-fuzz
corpus=fuzz-corpus/gguf
if ! command -v "$cxx" >/dev/null; then
  echo "fuzz: $cxx not found. Run: sudo apt-get install -y clang" >&2
  exit 1
fi

# Only the sources the reader needs, so the fuzzer builds in seconds and stays independent of
# the rest of ddcore.
reader_srcs=(ddcore/tensor/error.cpp ddcore/tensor/dtype.cpp ddcore/tensor/gguf_reader.cpp)
deps=("${reader_srcs[@]}" ddcore/tensor/gguf_writer.cpp ddcore/tensor/*.h tests/fuzz/*.cpp "$0")
flags=(-std=c++17 -g -O1 -Iddcore -Wall -Wextra)
mkdir -p "$out/artifacts" "$out/seeds" "$corpus"

stale() {  # true if $1 is missing or older than any dependency
  [ -f "$1" ] || return 0
  for d in "${deps[@]}"; do [ "$d" -nt "$1" ] && return 0; done
  return 1
}
if stale "$out/fuzz_gguf"; then
  echo "fuzz: building $out/fuzz_gguf" >&2
  "$cxx" "${flags[@]}" -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
    "${reader_srcs[@]}" tests/fuzz/fuzz_gguf.cpp -o "$out/fuzz_gguf"
fi
if stale "$out/make_seeds"; then
  echo "fuzz: building $out/make_seeds" >&2
  "$cxx" "${flags[@]}" "${reader_srcs[@]}" ddcore/tensor/gguf_writer.cpp tests/fuzz/make_seeds.cpp \
    -o "$out/make_seeds"
fi

if [ $# -gt 0 ]; then
  exec "$out/fuzz_gguf" "$@"
fi

"$out/make_seeds" "$out/seeds"
echo "fuzz: running for ${seconds}s (corpus $corpus, seeds $out/seeds)" >&2
exec "$out/fuzz_gguf" -max_total_time="$seconds" -max_len=16384 -timeout=10 -rss_limit_mb=2048 \
  -dict=tests/fuzz/gguf.dict -artifact_prefix="$out/artifacts/" -print_final_stats=1 \
  "$corpus" "$out/seeds"
