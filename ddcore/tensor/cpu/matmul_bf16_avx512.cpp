// AVX512_BF16 micro-kernel for matmul's bf16 precision. Same register tile as the AVX-512 f32
// kernel (14 rows x 32 columns in 28 zmm accumulators), but the driver packs both operands as
// bf16 pairs (Operands::Bf16Pairs): each step takes two k at once, and one vdpbf16ps adds two
// products to each of 16 f32 lanes, twice the work of an f32 FMA. Matmul only: B is always
// packed (t.b_offsets is never set for it).
#include <immintrin.h>

#include <cstring>
#include <utility>

#include "matmul_avx512_tile.h"

namespace dd::cpu::gemm {
namespace {

using avx512::kMr;
using avx512::kNr;

// The packed words are bf16 pairs kept in float storage; reinterpret the bits, no conversion.
inline __m512bh as_pairs(__m512 v) {
    __m512bh r;
    static_assert(sizeof(r) == sizeof(v), "a zmm of pairs is a zmm of floats");
    std::memcpy(&r, &v, sizeof(r));
    return r;
}

template <int Rows>
void tile_rows(const TileArgs& t) {
    __m512 lo[Rows], hi[Rows];
    avx512::start_tile<Rows>(t, lo, hi);
    const float* a = t.a;
    const float* b = t.b;
    const int64_t pairs = (t.kc + 1) / 2;  // an odd k block ends in a pair padded with zero
    for (int64_t p = 0; p < pairs; ++p, a += Rows, b += kNr) {
        const __m512bh b_lo = as_pairs(_mm512_loadu_ps(b)), b_hi = as_pairs(_mm512_loadu_ps(b + 16));
#pragma GCC unroll 14
        for (int i = 0; i < Rows; ++i) {
            const __m512bh ai = as_pairs(_mm512_set1_ps(a[i]));
            lo[i] = _mm512_dpbf16_ps(lo[i], ai, b_lo);
            hi[i] = _mm512_dpbf16_ps(hi[i], ai, b_hi);
        }
    }
    avx512::finish_tile<Rows>(t, lo, hi);
}

template <int... R>
TileFn pick(int rows, std::integer_sequence<int, R...>) {
    static constexpr TileFn fns[] = {tile_rows<R + 1>...};
    return fns[rows - 1];
}

void tile(const TileArgs& t) { pick(t.rows, std::make_integer_sequence<int, kMr>{})(t); }

} // namespace

TileFn tile_avx512_bf16() { return tile; }

} // namespace dd::cpu::gemm
