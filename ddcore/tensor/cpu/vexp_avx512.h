// Fast exp and exp2 on 16 floats, ~1 ulp (see vexp_coeffs.h); denormal results are exact
// (scalef), overflow gives inf, NaN stays NaN. Include only from *_avx512.cpp files.
#pragma once
// GCC 12 warns falsely about the _mm512_undefined_ps() that max/min/scalef/roundscale pass as
// their unused merge source (fixed in GCC 13); the pragma covers the header's lines.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop

#include "vexp_coeffs.h"

namespace dd::cpu::vexp {
// Unnamed: each TU keeps its own copy, so the linker can never merge one compiled with other
// ISA flags into a TU meant for a smaller CPU.
namespace {

inline __m512 poly6(const float (&c)[7], __m512 f) {
    __m512 p = _mm512_fmadd_ps(_mm512_set1_ps(c[6]), f, _mm512_set1_ps(c[5]));
    p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(c[4]));
    p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(c[3]));
    p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(c[2]));
    p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(c[1]));
    return _mm512_fmadd_ps(p, f, _mm512_set1_ps(c[0]));
}

// max/min return their second operand when either is NaN, so x goes second to keep NaN.
inline __m512 clamp(__m512 x, float lim) {
    return _mm512_min_ps(_mm512_set1_ps(lim), _mm512_max_ps(_mm512_set1_ps(-lim), x));
}

inline __m512 fast_exp2(__m512 x) {
    x = clamp(x, kExp2Clamp);
    const __m512 n = _mm512_roundscale_ps(x, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    return _mm512_scalef_ps(poly6(kExp2, _mm512_sub_ps(x, n)), n);
}

// 2^x for finite x <= 0 (softmax weights): no clamp needed, scalef takes any exponent.
inline __m512 fast_exp2_le0(__m512 x) {
    const __m512 n = _mm512_roundscale_ps(x, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    return _mm512_scalef_ps(poly6(kExp2, _mm512_sub_ps(x, n)), n);
}

inline __m512 fast_exp(__m512 x) {
    x = clamp(x, kExpClamp);
    const __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(x, _mm512_set1_ps(kLog2e)),
                                          _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(kLn2Hi), x);
    r = _mm512_fnmadd_ps(n, _mm512_set1_ps(kLn2Lo), r);
    return _mm512_scalef_ps(poly6(kExp, r), n);
}

} // namespace
} // namespace dd::cpu::vexp
