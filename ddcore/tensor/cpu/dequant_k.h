// SIMD dequantizers for the K-quants (Q4_K, Q5_K, Q6_K), byte-exact with the scalar reference
// ones in tensor/quant_k.cpp: they form the same f32 products in the same order (the files are
// built with -ffp-contract=off, so a multiply and a subtract are never fused on one side only).
#pragma once
#include <cstdint>

#include "../dtype.h"

namespace dd::cpu {

// dequantize_row (tensor/quant.h) with the active ISA's K-quant paths; other types, and ISAs
// without one, use the scalar converters.
void dequantize_row_simd(DType t, const void* src, float* y, int64_t n);

namespace dequant_k {

using Fn = void (*)(const void* blocks, float* y, int64_t n);  // n a multiple of 256
struct Table {
    Fn q4_k, q5_k, q6_k;
};
#if defined(DD_ARCH_X86)
Table table_avx2();
Table table_avx512();
#endif
#if defined(DD_ARCH_ARM64)
Table table_neon();
#endif

// 6-bit scale and min of sub-block j of a Q4_K / Q5_K super-block (ggml's get_scale_min_k4).
inline void scale_min(int j, const uint8_t* q, uint8_t* sc, uint8_t* m) {
    if (j < 4) {
        *sc = q[j] & 63;
        *m = q[j + 4] & 63;
    } else {
        *sc = uint8_t((q[j + 4] & 0xF) | ((q[j - 4] >> 6) << 4));
        *m = uint8_t((q[j + 4] >> 4) | ((q[j] >> 6) << 4));
    }
}

} // namespace dequant_k
} // namespace dd::cpu
