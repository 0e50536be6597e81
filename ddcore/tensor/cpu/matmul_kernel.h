// Internal interface between the blocked GEMM driver (gemm.cpp) and its per-ISA register
// micro-kernels (matmul_<isa>.cpp). A micro-kernel computes one tile of at most mr x nr outputs
// from a packed A panel and nr columns of B; everything about blocking, packing, threads and
// odd shapes is the driver's job.
#pragma once
#include <cstdint>

namespace dd::cpu::gemm {

// One output tile: c[i*ldc + j] for i < rows, j < nr.
//   A: packed panel of exactly `rows` rows, element (k, i) at a[k*rows + i].
//   B: row k of the tile's nr columns starts at b + (b_offsets ? b_offsets[k] : k*nr). The
//      offsets let convolutions read B straight out of an image without packing it.
//   Start value: the old c when accumulate, else row_init[i] + col_init[j] (either may be null,
//   meaning zeros). col_init, when given, holds nr values.
struct TileArgs {
    int64_t kc = 0;
    const float* a = nullptr;
    const float* b = nullptr;
    const int64_t* b_offsets = nullptr;
    float* c = nullptr;
    int64_t ldc = 0;
    int rows = 0;
    const float* row_init = nullptr;
    const float* col_init = nullptr;
    bool accumulate = false;
};

// How the driver packs A and B for a kernel. Bf16Rounded: f32 values rounded to bfloat16
// (nearest even), for the f32 kernels under matmul's bf16 precision. Bf16Pairs: each k pair
// folded into one 32-bit word (bf16 of the even k in the low half, of the odd k in the high
// half; an odd k block ends in a pair padded with zero), element (p, i) of a panel of width w
// at word p * w + i, for the AVX512_BF16 kernel.
enum class Operands { F32, Bf16Rounded, Bf16Pairs };

using TileFn = void (*)(const TileArgs& t);

struct Kernel {
    int mr, nr;              // register tile
    // Cache blocking: an A block of mc x kc (L2) runs over a B panel of kc x nc (shared by the
    // threads), `sweep` columns at a time: one A panel (mr x kc, L1) meets every strip of those
    // columns (kc x sweep, L2) before the next panel. kc % 32 == 0 (quant blocks).
    // kc_matmul replaces kc for matmul, whose packed weight panel is shared by the threads
    // and rebuilt per k block behind a barrier: deeper blocks mean fewer of those waits.
    int64_t mc, kc, nc, sweep, kc_matmul;
    TileFn tile;                                         // must not throw
    float (*dot)(const float* a, const float* b, int64_t n);  // for the few-rows path
    Operands operands = Operands::F32;
};

Kernel kernel_scalar();
#if defined(DD_ARCH_X86)
Kernel kernel_avx2();
Kernel kernel_avx512();
TileFn tile_avx512_bf16();  // kernel_avx512's tile on Bf16Pairs operands (AVX512_BF16)
#endif
#if defined(DD_ARCH_ARM64)
Kernel kernel_neon();
#endif

} // namespace dd::cpu::gemm
