// AVX-512 int8 micro-kernels (qgemm.h), shared by qgemm_avx512.cpp (VNNI: vpdpbusd; built with
// -mavx512vnni) and qgemm_bw_avx512.cpp (AVX-512BW only: vpmaddubsw + vpmaddwd). Include it
// from those two files only: everything here has internal linkage, so each file keeps its own
// copy compiled with its own flags (no VNNI instruction can leak into the BW kernel through a
// shared inline function picked by the linker).
//
// Layout: the packed weights of qgemm.h with width 16, so one zmm load (64 bytes) holds 4
// consecutive k of 16 columns: byte 4c + j of step `step` is column c, k = 4 step + j. That is
// exactly vpdpbusd's operand shape: int32 lane c gets sum_j u[4c + j] * a[4c + j], and with the
// 4 activation codes of that step broadcast to every lane, lane c accumulates column c's dot.
//
// Unsigned codes (0..63) enter vpdpbusd's unsigned operand as they are. Q8_0's signed codes w
// are flipped to u = w ^ 0x80 = w + 128 (0..255, unsigned), and the int32 sums start at
// -128 * sum(qa) of the sub-block (Acts::sum), so sum(u * qa) - 128 sum(qa) = sum(w * qa)
// exactly (|values| <= 32 * 255 * 127 < 2^31; vpdpbusd does not saturate).
// The BW kernel keeps AVX2's arithmetic: two vpmaddubsw summed in int16 (codes < 64: at most
// 4 * 63 * 127 < 2^15) before one vpmaddwd against ones; for Q8_0 |w| x (qa negated where
// w < 0), the vpsignb trick of AVX2 spelled with a mask (AVX-512 has no vpsignb; qa is never
// -128, so negating it cannot overflow; |-128| = 0x80 is 128 as an unsigned byte).
// Per sub-block the int32 sums are scaled into f32 accumulators as in the AVX2 kernel:
// acc += float(sum) * (da * dw) + (da * sum qa) * cw.
//
// Register tile: 6 rows x 2 groups (32 columns): 12 int32 sums + 12 f32 accumulators + 2
// weight vectors + 1-2 broadcasts, and the sub-block epilogue's dw, cw, da, da*sum: <= 30 of the
// 32 zmm registers, no spills. Per k step: 2 weight loads and 6 broadcast loads feed 12
// vpdpbusd (each 64 multiply-adds).
#pragma once
// GCC 12 warns about the self-initialised _mm512_undefined_*() inside its own AVX-512
// intrinsics (a -Wmaybe-uninitialized false positive, GCC bug 105593, fixed in GCC 13).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <immintrin.h>

#include <cstring>
#include <utility>

#include "qgemm.h"

namespace dd::cpu::qgemm {
namespace {

constexpr int kWidth = 16, kMr = 6, kGr = 2;

// 4 activation codes (one k step of one row) in every int32 lane.
inline __m512i broadcast4(const int8_t* p) {
    int32_t v;
    std::memcpy(&v, p, 4);
    return _mm512_set1_epi32(v);
}

inline __m512i load64(const uint8_t* p) { return _mm512_loadu_si512(reinterpret_cast<const void*>(p)); }

// Columns [16 g, 16 g + 16) that exist among the first `cols`.
inline __mmask16 col_mask(int cols, int g) {
    const int rem = cols - 16 * g;
    return rem >= 16 ? __mmask16(0xFFFF) : rem <= 0 ? __mmask16(0) : __mmask16((1u << rem) - 1u);
}

// Vnni: the vpdpbusd kernel (only instantiated in qgemm_avx512.cpp); else vpmaddubsw.
template <int R, int G, int S, bool Signed, bool Vnni>
void tile_fixed(const Tile& t) {
    constexpr int64_t kSubBytes = S * kWidth + 8 * kWidth;
    __m512 acc[R][G];
    for (int r = 0; r < R; ++r)
        for (int g = 0; g < G; ++g) acc[r][g] = _mm512_setzero_ps();

    const uint8_t* ws = t.w;
    for (int64_t s = 0; s < t.nsub; ++s, ws += kSubBytes) {
        __m512i sum[R][G];
        const int8_t* a = t.a.q + s * S;
        if constexpr (Vnni) {
            for (int r = 0; r < R; ++r) {
                // Signed: the offset correction -128 * sum(qa) of this row's sub-block.
                const __m512i init = Signed ? _mm512_set1_epi32(-128 * t.a.sum[r * t.a.ldsum + s])
                                            : _mm512_setzero_si512();
                for (int g = 0; g < G; ++g) sum[r][g] = init;
            }
            const __m512i flip = _mm512_set1_epi8(char(0x80));
#pragma GCC unroll 8
            for (int step = 0; step < S / 4; ++step) {
                __m512i wv[G];
                for (int g = 0; g < G; ++g) {
                    wv[g] = load64(ws + g * t.group_bytes + step * 64);
                    if (Signed) wv[g] = _mm512_xor_si512(wv[g], flip);
                }
                for (int r = 0; r < R; ++r) {
                    const __m512i av = broadcast4(a + r * t.a.ldq + step * 4);
                    for (int g = 0; g < G; ++g) sum[r][g] = _mm512_dpbusd_epi32(sum[r][g], wv[g], av);
                }
            }
        } else {
            for (int r = 0; r < R; ++r)
                for (int g = 0; g < G; ++g) sum[r][g] = _mm512_setzero_si512();
            const __m512i ones = _mm512_set1_epi16(1);
            if constexpr (Signed) {
                const __m512i zero = _mm512_setzero_si512();
#pragma GCC unroll 8
                for (int step = 0; step < S / 4; ++step) {
                    __m512i wabs[G];
                    __mmask64 neg[G];
                    for (int g = 0; g < G; ++g) {
                        const __m512i wv = load64(ws + g * t.group_bytes + step * 64);
                        wabs[g] = _mm512_abs_epi8(wv);
                        neg[g] = _mm512_movepi8_mask(wv);  // sign bits: w < 0
                    }
                    for (int r = 0; r < R; ++r) {
                        const __m512i av = broadcast4(a + r * t.a.ldq + step * 4);
                        for (int g = 0; g < G; ++g) {
                            const __m512i sa = _mm512_mask_sub_epi8(av, neg[g], zero, av);  // qa * sign(w)
                            const __m512i p = _mm512_maddubs_epi16(wabs[g], sa);
                            sum[r][g] = _mm512_add_epi32(sum[r][g], _mm512_madd_epi16(p, ones));
                        }
                    }
                }
            } else {
#pragma GCC unroll 4
                for (int step = 0; step < S / 4; step += 2) {
                    __m512i w0[G], w1[G];
                    for (int g = 0; g < G; ++g) {
                        w0[g] = load64(ws + g * t.group_bytes + step * 64);
                        w1[g] = load64(ws + g * t.group_bytes + step * 64 + 64);
                    }
                    for (int r = 0; r < R; ++r) {
                        const __m512i a0 = broadcast4(a + r * t.a.ldq + step * 4);
                        const __m512i a1 = broadcast4(a + r * t.a.ldq + step * 4 + 4);
                        for (int g = 0; g < G; ++g) {
                            const __m512i p = _mm512_add_epi16(_mm512_maddubs_epi16(w0[g], a0),
                                                               _mm512_maddubs_epi16(w1[g], a1));
                            sum[r][g] = _mm512_add_epi32(sum[r][g], _mm512_madd_epi16(p, ones));
                        }
                    }
                }
            }
        }
        __m512 dw[G], cw[G];
        for (int g = 0; g < G; ++g) {
            const auto* f = reinterpret_cast<const float*>(ws + g * t.group_bytes + S * kWidth);
            dw[g] = _mm512_loadu_ps(f);
            cw[g] = Signed ? _mm512_setzero_ps() : _mm512_loadu_ps(f + kWidth);
        }
        for (int r = 0; r < R; ++r) {
            const float* sa = t.a.s + r * t.a.lds + 2 * s;
            const __m512 da = _mm512_set1_ps(sa[0]);
            const __m512 ds = _mm512_set1_ps(sa[1]);
            for (int g = 0; g < G; ++g) {
                acc[r][g] = _mm512_fmadd_ps(_mm512_cvtepi32_ps(sum[r][g]), _mm512_mul_ps(da, dw[g]), acc[r][g]);
                if (!Signed) acc[r][g] = _mm512_fmadd_ps(ds, cw[g], acc[r][g]);
            }
        }
    }

    // Columns past cols (N) are neither read from bias nor stored: masked loads and stores.
    __m512 bias[G];
    __mmask16 mask[G];
    for (int g = 0; g < G; ++g) {
        mask[g] = col_mask(t.cols, g);
        bias[g] = t.bias ? _mm512_maskz_loadu_ps(mask[g], t.bias + g * kWidth) : _mm512_setzero_ps();
    }
    for (int r = 0; r < R; ++r) {
        float* y = t.y + r * t.ldy;
        for (int g = 0; g < G; ++g)
            _mm512_mask_storeu_ps(y + g * kWidth, mask[g], _mm512_add_ps(acc[r][g], bias[g]));
    }
}

// Row counts below mr (the last tile of a block) get their own instantiations, so the loops
// above always have compile-time bounds.
template <int S, bool Signed, bool Vnni, int... R>
void tile_rows(const Tile& t, std::integer_sequence<int, R...>) {
    static constexpr void (*fns[])(const Tile&) = {tile_fixed<R + 1, kGr, S, Signed, Vnni>...};
    fns[t.rows - 1](t);
}
template <int S, bool Signed, bool Vnni>
void tile_sub(const Tile& t) { tile_rows<S, Signed, Vnni>(t, std::make_integer_sequence<int, kMr>{}); }

template <bool Vnni>
void tile(const Tile& t, int sub, bool signed_q) {
    if (sub == 16) return tile_sub<16, false, Vnni>(t);
    return signed_q ? tile_sub<32, true, Vnni>(t) : tile_sub<32, false, Vnni>(t);
}

} // namespace
} // namespace dd::cpu::qgemm
