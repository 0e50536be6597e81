// Fast exp and exp2 on 8 floats, ~1 ulp (see vexp_coeffs.h) for normal results; results
// below 2^-126 flush to 0, overflow gives inf, NaN stays NaN. Include only from *_avx2.cpp.
#pragma once
#include <immintrin.h>

#include "vexp_coeffs.h"

namespace dd::cpu::vexp {
// Unnamed: each TU keeps its own copy, so the linker can never merge one compiled with other
// ISA flags into a TU meant for a smaller CPU.
namespace {

inline __m256 poly6(const float (&c)[7], __m256 f) {
    __m256 p = _mm256_fmadd_ps(_mm256_set1_ps(c[6]), f, _mm256_set1_ps(c[5]));
    p = _mm256_fmadd_ps(p, f, _mm256_set1_ps(c[4]));
    p = _mm256_fmadd_ps(p, f, _mm256_set1_ps(c[3]));
    p = _mm256_fmadd_ps(p, f, _mm256_set1_ps(c[2]));
    p = _mm256_fmadd_ps(p, f, _mm256_set1_ps(c[1]));
    return _mm256_fmadd_ps(p, f, _mm256_set1_ps(c[0]));
}

// max/min return their second operand when either is NaN, so x goes second to keep NaN.
inline __m256 clamp(__m256 x, float lim) {
    return _mm256_min_ps(_mm256_set1_ps(lim), _mm256_max_ps(_mm256_set1_ps(-lim), x));
}

// p * 2^n for integral n: the biased exponent n + 127 clamped to [0, 255] is 0.0 below the
// normal range and inf above it.
inline __m256 scale_pow2(__m256 p, __m256 n) {
    __m256i e = _mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127));
    e = _mm256_min_epi32(_mm256_max_epi32(e, _mm256_setzero_si256()), _mm256_set1_epi32(255));
    return _mm256_mul_ps(p, _mm256_castsi256_ps(_mm256_slli_epi32(e, 23)));
}

inline __m256 fast_exp2(__m256 x) {
    x = clamp(x, kExp2Clamp);
    const __m256 n = _mm256_floor_ps(x);
    return scale_pow2(poly6(kExp2, _mm256_sub_ps(x, n)), n);
}

// 2^x for finite x <= 0 (softmax weights): one clamp at -127 keeps the biased exponent in
// [0, 127], so scale_pow2's integer clamps are not needed.
inline __m256 fast_exp2_le0(__m256 x) {
    x = _mm256_max_ps(_mm256_set1_ps(-127.0f), x);
    const __m256 n = _mm256_floor_ps(x);
    const __m256i e = _mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127));
    const __m256 p = poly6(kExp2, _mm256_sub_ps(x, n));
    return _mm256_mul_ps(p, _mm256_castsi256_ps(_mm256_slli_epi32(e, 23)));
}

inline __m256 fast_exp(__m256 x) {
    x = clamp(x, kExpClamp);
    const __m256 n = _mm256_floor_ps(_mm256_mul_ps(x, _mm256_set1_ps(kLog2e)));
    __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(kLn2Hi), x);
    r = _mm256_fnmadd_ps(n, _mm256_set1_ps(kLn2Lo), r);
    return scale_pow2(poly6(kExp, r), n);
}

} // namespace
} // namespace dd::cpu::vexp
