// AVX-512 K-quant dequantizers (dequant_k.h): the codes are assembled 32 at a time in ymm (as
// in dequant_k_avx2.cpp), widened to f32 16 at a time in zmm, then y = (d*sc) * q - (dmin*m)
// (Q4_K, Q5_K) or y = (d*sc) * (q - 32) (Q6_K), rounded exactly as the scalar code rounds it:
// one f32 multiply, one f32 subtract, never fused (this file is built with -ffp-contract=off),
// the scales d*sc and dmin*m formed in scalar f32 just as tensor/quant_k.cpp forms them.
// GCC 12 warns about the self-initialised _mm512_undefined_*() inside its own AVX-512
// intrinsics (a -Wmaybe-uninitialized false positive, GCC bug 105593, fixed in GCC 13).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <immintrin.h>

#include <type_traits>

#include "../quant.h"
#include "dequant_k.h"

namespace dd::cpu::dequant_k {
namespace {

// 16 byte codes (unsigned, or signed) as 16 floats.
template <bool Signed>
inline __m512 to_f32(__m128i codes) {
    return _mm512_cvtepi32_ps(Signed ? _mm512_cvtepi8_epi32(codes) : _mm512_cvtepu8_epi32(codes));
}

// y[0..32) = d * codes - m for 32 unsigned byte codes (code i goes to y[i]).
inline void store32(float* y, __m256i codes, float d, float m) {
    const __m512 vd = _mm512_set1_ps(d), vm = _mm512_set1_ps(m);
    const __m512 f0 = to_f32<false>(_mm256_castsi256_si128(codes));
    const __m512 f1 = to_f32<false>(_mm256_extracti128_si256(codes, 1));
    _mm512_storeu_ps(y, _mm512_sub_ps(_mm512_mul_ps(f0, vd), vm));
    _mm512_storeu_ps(y + 16, _mm512_sub_ps(_mm512_mul_ps(f1, vd), vm));
}

inline __m256i load32(const uint8_t* p) { return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)); }

// The fifth bit of sub-block j: 16 in the bytes where bit j of qh[l] is set.
inline __m256i high_bit(__m256i qh, int j) {
    const __mmask32 set = _mm256_test_epi8_mask(qh, _mm256_set1_epi8(char(1 << j)));
    return _mm256_maskz_mov_epi8(set, _mm256_set1_epi8(16));
}

template <bool Five>
void q45_k(const void* src, float* y, int64_t n) {
    const __m256i low4 = _mm256_set1_epi8(0x0F);
    using Block = std::conditional_t<Five, BlockQ5_K, BlockQ4_K>;
    const auto* x = static_cast<const Block*>(src);
    for (int64_t b = 0; b < n / QK_K; ++b) {
        const float d = fp16_to_fp32(x[b].d), dmin = fp16_to_fp32(x[b].dmin);
        __m256i qh = _mm256_setzero_si256();
        if constexpr (Five) qh = load32(x[b].qh);
        for (int g = 0; g < 4; ++g, y += 64) {
            const __m256i q = load32(x[b].qs + 32 * g);
            __m256i lo = _mm256_and_si256(q, low4), hi = _mm256_and_si256(_mm256_srli_epi16(q, 4), low4);
            if constexpr (Five) {
                lo = _mm256_or_si256(lo, high_bit(qh, 2 * g));
                hi = _mm256_or_si256(hi, high_bit(qh, 2 * g + 1));
            }
            uint8_t sc, m;
            scale_min(2 * g, x[b].scales, &sc, &m);
            store32(y, lo, d * sc, dmin * m);
            scale_min(2 * g + 1, x[b].scales, &sc, &m);
            store32(y + 32, hi, d * sc, dmin * m);
        }
    }
}

// y[0..32) = (d * sc[0]) * (q - 32) for codes 0..15, (d * sc[1]) * (q - 32) for 16..31: one
// zmm per scale.
inline void store32_q6(float* y, __m256i codes, float d, const int8_t* sc) {
    const __m256i q = _mm256_sub_epi8(codes, _mm256_set1_epi8(32));
    _mm512_storeu_ps(y, _mm512_mul_ps(_mm512_set1_ps(d * sc[0]), to_f32<true>(_mm256_castsi256_si128(q))));
    _mm512_storeu_ps(y + 16, _mm512_mul_ps(_mm512_set1_ps(d * sc[1]), to_f32<true>(_mm256_extracti128_si256(q, 1))));
}

void q6_k(const void* src, float* y, int64_t n) {
    const auto* x = static_cast<const BlockQ6_K*>(src);
    const __m256i low4 = _mm256_set1_epi8(0x0F), low2 = _mm256_set1_epi8(3);
    for (int64_t b = 0; b < n / QK_K; ++b) {
        const float d = fp16_to_fp32(x[b].d);
        for (int h = 0; h < 2; ++h, y += 128) {
            const __m256i l0 = load32(x[b].ql + 64 * h), l1 = load32(x[b].ql + 64 * h + 32);
            const __m256i qh = load32(x[b].qh + 32 * h);
            auto top = [&](int shift) {  // bits shift, shift+1 of qh, moved to bits 4-5
                return _mm256_slli_epi16(_mm256_and_si256(_mm256_srli_epi16(qh, shift), low2), 4);
            };
            const int8_t* sc = x[b].scales + 8 * h;
            store32_q6(y, _mm256_or_si256(_mm256_and_si256(l0, low4), top(0)), d, sc);
            store32_q6(y + 32, _mm256_or_si256(_mm256_and_si256(l1, low4), top(2)), d, sc + 2);
            store32_q6(y + 64, _mm256_or_si256(_mm256_and_si256(_mm256_srli_epi16(l0, 4), low4), top(4)), d, sc + 4);
            store32_q6(y + 96, _mm256_or_si256(_mm256_and_si256(_mm256_srli_epi16(l1, 4), low4), top(6)), d, sc + 6);
        }
    }
}

} // namespace

Table table_avx512() { return Table{q45_k<false>, q45_k<true>, q6_k}; }

} // namespace dd::cpu::dequant_k
