// AVX-512 micro-kernel: 14 rows x 32 columns held in 28 zmm accumulators; each k step loads two
// B vectors and broadcasts 14 A values, so the two FMA ports stay busy with loads to spare.
#include <immintrin.h>

#include <utility>

#include "matmul_kernel.h"

namespace dd::cpu::gemm {
namespace {

constexpr int kMr = 14, kNr = 32;

// Indirect: B rows through t.b_offsets; a template flag so the k loop has no branch.
template <int Rows, bool Indirect>
void tile_rows(const TileArgs& t) {
    float* const c = t.c;
    const int64_t ldc = t.ldc;
    // The old C is added after the k loop, not loaded before it: C is usually not cached, and
    // the prefetches issued here have the whole loop to bring it in.
#pragma GCC unroll 14
    for (int i = 0; i < Rows; ++i) {
        __builtin_prefetch(c + i * ldc, 1);
        __builtin_prefetch(c + i * ldc + kNr - 1, 1);
    }
    __m512 lo[Rows], hi[Rows];
    {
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
    const float* a = t.a;
    const int64_t* off = t.b_offsets;
    for (int64_t k = 0; k < t.kc; ++k, a += Rows) {
        const float* b = t.b + (Indirect ? off[k] : k * kNr);
        const __m512 b_lo = _mm512_loadu_ps(b), b_hi = _mm512_loadu_ps(b + 16);
#pragma GCC unroll 14
        for (int i = 0; i < Rows; ++i) {
            const __m512 ai = _mm512_set1_ps(a[i]);
            lo[i] = _mm512_fmadd_ps(ai, b_lo, lo[i]);
            hi[i] = _mm512_fmadd_ps(ai, b_hi, hi[i]);
        }
    }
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

template <int... R>
TileFn pick(const TileArgs& t, std::integer_sequence<int, R...>) {
    static constexpr TileFn packed[] = {tile_rows<R + 1, false>...};
    static constexpr TileFn indirect[] = {tile_rows<R + 1, true>...};
    return (t.b_offsets ? indirect : packed)[t.rows - 1];
}

void tile(const TileArgs& t) { pick(t, std::make_integer_sequence<int, kMr>{})(t); }

float dot(const float* a, const float* b, int64_t n) {
    __m512 s0 = _mm512_setzero_ps(), s1 = _mm512_setzero_ps();
    __m512 s2 = _mm512_setzero_ps(), s3 = _mm512_setzero_ps();
    int64_t i = 0;
    for (; i + 64 <= n; i += 64) {
        s0 = _mm512_fmadd_ps(_mm512_loadu_ps(a + i), _mm512_loadu_ps(b + i), s0);
        s1 = _mm512_fmadd_ps(_mm512_loadu_ps(a + i + 16), _mm512_loadu_ps(b + i + 16), s1);
        s2 = _mm512_fmadd_ps(_mm512_loadu_ps(a + i + 32), _mm512_loadu_ps(b + i + 32), s2);
        s3 = _mm512_fmadd_ps(_mm512_loadu_ps(a + i + 48), _mm512_loadu_ps(b + i + 48), s3);
    }
    for (; i + 16 <= n; i += 16)
        s0 = _mm512_fmadd_ps(_mm512_loadu_ps(a + i), _mm512_loadu_ps(b + i), s0);
    if (i < n) {
        const __mmask16 m = __mmask16((1u << (n - i)) - 1);
        s1 = _mm512_fmadd_ps(_mm512_maskz_loadu_ps(m, a + i), _mm512_maskz_loadu_ps(m, b + i), s1);
    }
    // Spelled out: GCC 12's _mm512_reduce_add_ps trips -Wuninitialized in its own header.
    alignas(64) float lanes[16];
    _mm512_store_ps(lanes, _mm512_add_ps(_mm512_add_ps(s0, s1), _mm512_add_ps(s2, s3)));
    for (int w = 8; w > 0; w /= 2)
        for (int l = 0; l < w; ++l) lanes[l] += lanes[l + w];
    return lanes[0];
}

} // namespace

Kernel kernel_avx512() { return Kernel{kMr, kNr, 168, 512, 4608, 512, 512, tile, dot}; }

} // namespace dd::cpu::gemm
