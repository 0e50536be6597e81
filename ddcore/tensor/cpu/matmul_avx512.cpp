// AVX-512 micro-kernel: 14 rows x 32 columns held in 28 zmm accumulators; each k step loads two
// B vectors and broadcasts 14 A values, so the two FMA ports stay busy with loads to spare.
#include <immintrin.h>

#include <utility>

#include "matmul_avx512_tile.h"

namespace dd::cpu::gemm {
namespace {

using avx512::kMr;
using avx512::kNr;

// Indirect: B rows through t.b_offsets; a template flag so the k loop has no branch.
template <int Rows, bool Indirect>
void tile_rows(const TileArgs& t) {
    __m512 lo[Rows], hi[Rows];
    avx512::start_tile<Rows>(t, lo, hi);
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
    avx512::finish_tile<Rows>(t, lo, hi);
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
