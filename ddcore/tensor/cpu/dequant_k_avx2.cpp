// AVX2 K-quant dequantizers (dequant_k.h): 32 codes per vector, widened to f32 8 at a time,
// then y = (d*sc) * q - (dmin*m) exactly as the scalar code rounds it.
#include <immintrin.h>

#include <type_traits>

#include "../quant.h"
#include "dequant_k.h"

namespace dd::cpu::dequant_k {
namespace {

// y[0..32) = d * codes - m for 32 unsigned (Signed: signed) byte codes.
template <bool Signed>
inline void store32(float* y, __m256i codes, float d, float m) {
    const __m256 vd = _mm256_set1_ps(d), vm = _mm256_set1_ps(m);
    for (int i = 0; i < 4; ++i) {
        const __m128i part = i < 2 ? _mm256_castsi256_si128(codes) : _mm256_extracti128_si256(codes, 1);
        const __m128i eight = (i & 1) ? _mm_srli_si128(part, 8) : part;
        const __m256i wide = Signed ? _mm256_cvtepi8_epi32(eight) : _mm256_cvtepu8_epi32(eight);
        _mm256_storeu_ps(y + 8 * i, _mm256_sub_ps(_mm256_mul_ps(_mm256_cvtepi32_ps(wide), vd), vm));
    }
}

inline __m256i load32(const uint8_t* p) { return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)); }

// The fifth bit of sub-block j: 16 where bit j of qh[l] is set.
inline __m256i high_bit(__m256i qh, int j) {
    const __m256i bit = _mm256_set1_epi8(char(1 << j));
    return _mm256_and_si256(_mm256_cmpeq_epi8(_mm256_and_si256(qh, bit), bit), _mm256_set1_epi8(16));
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
            store32<false>(y, lo, d * sc, dmin * m);
            scale_min(2 * g + 1, x[b].scales, &sc, &m);
            store32<false>(y + 32, hi, d * sc, dmin * m);
        }
    }
}

// y = (d * sc) * (q - 32) with a new scale every 16 values: two half stores per 32 codes.
inline void store32_q6(float* y, __m256i codes, float d, const int8_t* sc) {
    const __m256i q = _mm256_sub_epi8(codes, _mm256_set1_epi8(32));
    for (int i = 0; i < 4; ++i) {
        const __m128i part = i < 2 ? _mm256_castsi256_si128(q) : _mm256_extracti128_si256(q, 1);
        const __m128i eight = (i & 1) ? _mm_srli_si128(part, 8) : part;
        const __m256 f = _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(eight));
        _mm256_storeu_ps(y + 8 * i, _mm256_mul_ps(_mm256_set1_ps(d * sc[i / 2]), f));
    }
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

Table table_avx2() { return Table{q45_k<false>, q45_k<true>, q6_k}; }

} // namespace dd::cpu::dequant_k
