// The frame the AVX-512 micro-kernels share (f32 in matmul_avx512.cpp, bf16 in
// matmul_bf16_avx512.cpp): Rows x 32 outputs in two zmm per row. start_tile prefetches C and
// sets the accumulators' start values; finish_tile adds the old C (when accumulating) and
// stores. The kernels differ only in their k loop. Included only by files built with AVX-512.
#pragma once
#include <immintrin.h>

#include "matmul_kernel.h"

namespace dd::cpu::gemm::avx512 {

constexpr int kMr = 14, kNr = 32;

template <int Rows>
__attribute__((always_inline)) inline void start_tile(const TileArgs& t, __m512 (&lo)[Rows], __m512 (&hi)[Rows]) {
    // The old C is added after the k loop, not loaded before it: C is usually not cached, and
    // the prefetches issued here have the whole loop to bring it in.
#pragma GCC unroll 14
    for (int i = 0; i < Rows; ++i) {
        __builtin_prefetch(t.c + i * t.ldc, 1);
        __builtin_prefetch(t.c + i * t.ldc + kNr - 1, 1);
    }
    const bool init = !t.accumulate;
    const __m512 col_lo = init && t.col_init ? _mm512_loadu_ps(t.col_init) : _mm512_setzero_ps();
    const __m512 col_hi = init && t.col_init ? _mm512_loadu_ps(t.col_init + 16) : _mm512_setzero_ps();
#pragma GCC unroll 14
    for (int i = 0; i < Rows; ++i) {
        const __m512 r = _mm512_set1_ps(init && t.row_init ? t.row_init[i] : 0.0f);
        lo[i] = _mm512_add_ps(col_lo, r);
        hi[i] = _mm512_add_ps(col_hi, r);
    }
}

template <int Rows>
__attribute__((always_inline)) inline void finish_tile(const TileArgs& t, __m512 (&lo)[Rows], __m512 (&hi)[Rows]) {
    float* const c = t.c;
    const int64_t ldc = t.ldc;
    if (t.accumulate) {
#pragma GCC unroll 14
        for (int i = 0; i < Rows; ++i) {
            lo[i] = _mm512_add_ps(lo[i], _mm512_loadu_ps(c + i * ldc));
            hi[i] = _mm512_add_ps(hi[i], _mm512_loadu_ps(c + i * ldc + 16));
        }
    }
#pragma GCC unroll 14
    for (int i = 0; i < Rows; ++i) {
        _mm512_storeu_ps(c + i * ldc, lo[i]);
        _mm512_storeu_ps(c + i * ldc + 16, hi[i]);
    }
}

} // namespace dd::cpu::gemm::avx512
