// AVX2 int8 micro-kernel (qgemm.h). A weight vector holds 4 consecutive k of 8 columns; one
// broadcast of 4 activation codes meets it in vpmaddubsw (unsigned weight codes x signed
// activations; codes < 64 keep the pair sums below the int16 limit) and vpmaddwd against ones
// widens to 8 int32 column sums. Q8_0 codes are signed: |w| x sign(a, w), as ggml does.
// Per sub-block the int32 sums are scaled into f32 accumulators (da * dw, plus the offset term
// da * sum(qa) * cw), so a tile of mr rows x gr groups keeps 2 * mr * gr accumulators.
#include <immintrin.h>

#include <cstring>
#include <utility>

#include "qgemm.h"

namespace dd::cpu::qgemm {
namespace {

constexpr int kWidth = 8, kMr = 3, kGr = 2;

inline __m256i broadcast4(const int8_t* p) {
    int32_t v;
    std::memcpy(&v, p, 4);
    return _mm256_set1_epi32(v);
}

inline __m256i load(const uint8_t* p) { return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)); }

template <int R, int G, int S, bool Signed>
void tile_fixed(const Tile& t) {
    constexpr int64_t kSubBytes = S * kWidth + 8 * kWidth;
    const __m256i ones = _mm256_set1_epi16(1);
    __m256 acc[R][G];
    for (int r = 0; r < R; ++r)
        for (int g = 0; g < G; ++g) acc[r][g] = _mm256_setzero_ps();

    const uint8_t* ws = t.w;
    for (int64_t s = 0; s < t.nsub; ++s, ws += kSubBytes) {
        __m256i sum[R][G];
        for (int r = 0; r < R; ++r)
            for (int g = 0; g < G; ++g) sum[r][g] = _mm256_setzero_si256();
        const int8_t* a = t.a.q + s * S;
        if constexpr (Signed) {
#pragma GCC unroll 8
            for (int step = 0; step < S / 4; ++step) {
                __m256i wv[G], wabs[G];
                for (int g = 0; g < G; ++g) {
                    wv[g] = load(ws + g * t.group_bytes + step * 32);
                    wabs[g] = _mm256_abs_epi8(wv[g]);
                }
                for (int r = 0; r < R; ++r) {
                    const __m256i av = broadcast4(a + r * t.a.ldq + step * 4);
                    for (int g = 0; g < G; ++g) {
                        const __m256i p = _mm256_maddubs_epi16(wabs[g], _mm256_sign_epi8(av, wv[g]));
                        sum[r][g] = _mm256_add_epi32(sum[r][g], _mm256_madd_epi16(p, ones));
                    }
                }
            }
        } else {
            // Codes < 64: two vpmaddubsw results add up to at most 4 * 63 * 127 < 2^15, so
            // pairs of steps share one widening.
#pragma GCC unroll 4
            for (int step = 0; step < S / 4; step += 2) {
                __m256i w0[G], w1[G];
                for (int g = 0; g < G; ++g) {
                    w0[g] = load(ws + g * t.group_bytes + step * 32);
                    w1[g] = load(ws + g * t.group_bytes + step * 32 + 32);
                }
                for (int r = 0; r < R; ++r) {
                    const __m256i a0 = broadcast4(a + r * t.a.ldq + step * 4);
                    const __m256i a1 = broadcast4(a + r * t.a.ldq + step * 4 + 4);
                    for (int g = 0; g < G; ++g) {
                        const __m256i p = _mm256_add_epi16(_mm256_maddubs_epi16(w0[g], a0),
                                                           _mm256_maddubs_epi16(w1[g], a1));
                        sum[r][g] = _mm256_add_epi32(sum[r][g], _mm256_madd_epi16(p, ones));
                    }
                }
            }
        }
        __m256 dw[G], cw[G];
        for (int g = 0; g < G; ++g) {
            const auto* f = reinterpret_cast<const float*>(ws + g * t.group_bytes + S * kWidth);
            dw[g] = _mm256_loadu_ps(f);
            if (!Signed) cw[g] = _mm256_loadu_ps(f + kWidth);
        }
        for (int r = 0; r < R; ++r) {
            const float* sa = t.a.s + r * t.a.lds + 2 * s;
            const __m256 da = _mm256_set1_ps(sa[0]);
            const __m256 ds = _mm256_set1_ps(sa[1]);
            for (int g = 0; g < G; ++g) {
                acc[r][g] = _mm256_fmadd_ps(_mm256_cvtepi32_ps(sum[r][g]), _mm256_mul_ps(da, dw[g]), acc[r][g]);
                if (!Signed) acc[r][g] = _mm256_fmadd_ps(ds, cw[g], acc[r][g]);
            }
        }
    }

    const bool full = t.cols == G * kWidth;
    alignas(32) float bias[G * kWidth] = {};
    if (t.bias) std::memcpy(bias, t.bias, sizeof(float) * size_t(t.cols));
    for (int r = 0; r < R; ++r) {
        float* y = t.y + r * t.ldy;
        alignas(32) float out[G * kWidth];
        for (int g = 0; g < G; ++g) {
            const __m256 v = _mm256_add_ps(acc[r][g], _mm256_load_ps(bias + g * kWidth));
            if (full) _mm256_storeu_ps(y + g * kWidth, v);
            else _mm256_store_ps(out + g * kWidth, v);
        }
        if (!full) std::memcpy(y, out, sizeof(float) * size_t(t.cols));
    }
}

// Row counts below mr (the last tile of a block) get their own instantiations, so the loops
// above always have compile-time bounds.
template <int S, bool Signed, int... R>
void tile_rows(const Tile& t, std::integer_sequence<int, R...>) {
    static constexpr void (*fns[])(const Tile&) = {tile_fixed<R + 1, kGr, S, Signed>...};
    fns[t.rows - 1](t);
}
template <int S, bool Signed>
void tile_sub(const Tile& t) { tile_rows<S, Signed>(t, std::make_integer_sequence<int, kMr>{}); }

void tile(const Tile& t, int sub, bool signed_q) {
    if (sub == 16) return tile_sub<16, false>(t);
    return signed_q ? tile_sub<32, true>(t) : tile_sub<32, false>(t);
}

} // namespace

Kernel kernel_avx2() { return Kernel{kWidth, kMr, kGr, tile, "avx2"}; }

} // namespace dd::cpu::qgemm
