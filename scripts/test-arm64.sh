#!/usr/bin/env bash
# Cross-builds ddcore and the op tests for arm64 (NEON paths included) and runs them under
# qemu user emulation, so portability is tested rather than claimed.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/ensure-deps.sh g++-aarch64-linux-gnu qemu-user-static
BUILD=build-arm64
# Header-only dependencies come from the host; expose only their own folders to the cross build.
mkdir -p $BUILD/host-include
for d in doctest nlohmann; do ln -sfn /usr/include/$d $BUILD/host-include/$d; done
cmake -S . -B $BUILD -DCMAKE_TOOLCHAIN_FILE=scripts/aarch64-toolchain.cmake \
      -DCMAKE_CXX_FLAGS="-isystem $PWD/$BUILD/host-include" -DDOCTEST_INCLUDE=$PWD/$BUILD/host-include -DDD_TEST_TOOL_DEPS=OFF >/dev/null
tests=(test_quant test_quant_k test_matmul test_matmul_int8 test_dequant_k test_conv test_attention test_graph_ops test_gguf)
cmake --build $BUILD -j "$(nproc)" --target "${tests[@]}"
export QEMU_LD_PREFIX=/usr/aarch64-linux-gnu
fail=0
for t in "${tests[@]}"; do
  echo "== $t (arm64, qemu)"
  qemu-aarch64-static "$BUILD/tests/$t" || fail=1
done
exit $fail
