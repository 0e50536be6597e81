// AVX2/FMA micro-kernel: 6 rows x 16 columns in 12 ymm accumulators, leaving registers for two
// B vectors and one broadcast (16 ymm registers in all).
#include <immintrin.h>

#include <utility>

#include "matmul_kernel.h"

namespace dd::cpu::gemm {
namespace {

constexpr int kMr = 6, kNr = 16;

// Indirect: B rows through t.b_offsets; a template flag so the k loop has no branch.
template <int Rows, bool Indirect>
void tile_rows(const TileArgs& t) {
    float* const c = t.c;
    const int64_t ldc = t.ldc;
    // The old C is added after the k loop, not loaded before it: C is usually not cached, and
    // the prefetches issued here have the whole loop to bring it in.
#pragma GCC unroll 6
    for (int i = 0; i < Rows; ++i) {
        __builtin_prefetch(c + i * ldc, 1);
        __builtin_prefetch(c + i * ldc + kNr - 1, 1);
    }
    __m256 lo[Rows], hi[Rows];
    {
        const bool init = !t.accumulate;
        const __m256 col_lo = init && t.col_init ? _mm256_loadu_ps(t.col_init) : _mm256_setzero_ps();
        const __m256 col_hi = init && t.col_init ? _mm256_loadu_ps(t.col_init + 8) : _mm256_setzero_ps();
#pragma GCC unroll 6
        for (int i = 0; i < Rows; ++i) {
            const __m256 r = _mm256_set1_ps(init && t.row_init ? t.row_init[i] : 0.0f);
            lo[i] = _mm256_add_ps(col_lo, r);
            hi[i] = _mm256_add_ps(col_hi, r);
        }
    }
    const float* a = t.a;
    const int64_t* off = t.b_offsets;
    for (int64_t k = 0; k < t.kc; ++k, a += Rows) {
        const float* b = t.b + (Indirect ? off[k] : k * kNr);
        const __m256 b_lo = _mm256_loadu_ps(b), b_hi = _mm256_loadu_ps(b + 8);
#pragma GCC unroll 6
        for (int i = 0; i < Rows; ++i) {
            const __m256 ai = _mm256_broadcast_ss(a + i);
            lo[i] = _mm256_fmadd_ps(ai, b_lo, lo[i]);
            hi[i] = _mm256_fmadd_ps(ai, b_hi, hi[i]);
        }
    }
    if (t.accumulate) {
#pragma GCC unroll 6
        for (int i = 0; i < Rows; ++i) {
            lo[i] = _mm256_add_ps(lo[i], _mm256_loadu_ps(c + i * ldc));
            hi[i] = _mm256_add_ps(hi[i], _mm256_loadu_ps(c + i * ldc + 8));
        }
    }
#pragma GCC unroll 6
    for (int i = 0; i < Rows; ++i) {
        _mm256_storeu_ps(c + i * ldc, lo[i]);
        _mm256_storeu_ps(c + i * ldc + 8, hi[i]);
    }
}

template <int... R>
TileFn pick(const TileArgs& t, std::integer_sequence<int, R...>) {
    static constexpr TileFn packed[] = {tile_rows<R + 1, false>...};
    static constexpr TileFn indirect[] = {tile_rows<R + 1, true>...};
    return (t.b_offsets ? indirect : packed)[t.rows - 1];
}

void tile(const TileArgs& t) { pick(t, std::make_integer_sequence<int, kMr>{})(t); }

float hsum(__m256 v) {
    __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    s = _mm_add_ss(s, _mm_movehdup_ps(s));
    return _mm_cvtss_f32(s);
}

float dot(const float* a, const float* b, int64_t n) {
    __m256 s0 = _mm256_setzero_ps(), s1 = _mm256_setzero_ps();
    __m256 s2 = _mm256_setzero_ps(), s3 = _mm256_setzero_ps();
    int64_t i = 0;
    for (; i + 32 <= n; i += 32) {
        s0 = _mm256_fmadd_ps(_mm256_loadu_ps(a + i), _mm256_loadu_ps(b + i), s0);
        s1 = _mm256_fmadd_ps(_mm256_loadu_ps(a + i + 8), _mm256_loadu_ps(b + i + 8), s1);
        s2 = _mm256_fmadd_ps(_mm256_loadu_ps(a + i + 16), _mm256_loadu_ps(b + i + 16), s2);
        s3 = _mm256_fmadd_ps(_mm256_loadu_ps(a + i + 24), _mm256_loadu_ps(b + i + 24), s3);
    }
    for (; i + 8 <= n; i += 8)
        s0 = _mm256_fmadd_ps(_mm256_loadu_ps(a + i), _mm256_loadu_ps(b + i), s0);
    float s = hsum(_mm256_add_ps(_mm256_add_ps(s0, s1), _mm256_add_ps(s2, s3)));
    for (; i < n; ++i) s += a[i] * b[i];
    return s;
}

} // namespace

Kernel kernel_avx2() { return Kernel{kMr, kNr, 144, 256, 4608, 512, 768, tile, dot}; }

} // namespace dd::cpu::gemm
