// Fast exp and exp2 on 4 floats, ~1 ulp (see vexp_coeffs.h) for normal results; results
// below 2^-126 flush to 0, overflow gives inf, NaN stays NaN. Include only from *_neon.cpp.
#pragma once
#include <arm_neon.h>

#include "vexp_coeffs.h"

namespace dd::cpu::vexp {
// Unnamed: each TU keeps its own copy, so the linker can never merge one compiled with other
// ISA flags into a TU meant for a smaller CPU.
namespace {

inline float32x4_t poly6(const float (&c)[7], float32x4_t f) {
    float32x4_t p = vfmaq_f32(vdupq_n_f32(c[5]), vdupq_n_f32(c[6]), f);
    p = vfmaq_f32(vdupq_n_f32(c[4]), p, f);
    p = vfmaq_f32(vdupq_n_f32(c[3]), p, f);
    p = vfmaq_f32(vdupq_n_f32(c[2]), p, f);
    p = vfmaq_f32(vdupq_n_f32(c[1]), p, f);
    return vfmaq_f32(vdupq_n_f32(c[0]), p, f);
}

// vmaxq/vminq propagate NaN on AArch64.
inline float32x4_t clamp(float32x4_t x, float lim) {
    return vminq_f32(vdupq_n_f32(lim), vmaxq_f32(vdupq_n_f32(-lim), x));
}

// p * 2^n for integral n: the biased exponent n + 127 clamped to [0, 255] is 0.0 below the
// normal range and inf above it.
inline float32x4_t scale_pow2(float32x4_t p, float32x4_t n) {
    int32x4_t e = vaddq_s32(vcvtq_s32_f32(n), vdupq_n_s32(127));
    e = vminq_s32(vmaxq_s32(e, vdupq_n_s32(0)), vdupq_n_s32(255));
    return vmulq_f32(p, vreinterpretq_f32_s32(vshlq_n_s32(e, 23)));
}

inline float32x4_t fast_exp2(float32x4_t x) {
    x = clamp(x, kExp2Clamp);
    const float32x4_t n = vrndmq_f32(x);
    return scale_pow2(poly6(kExp2, vsubq_f32(x, n)), n);
}

// 2^x for finite x <= 0 (softmax weights): one clamp at -127 keeps the biased exponent in
// [0, 127], so scale_pow2's integer clamps are not needed.
inline float32x4_t fast_exp2_le0(float32x4_t x) {
    x = vmaxq_f32(vdupq_n_f32(-127.0f), x);
    const float32x4_t n = vrndmq_f32(x);
    const int32x4_t e = vaddq_s32(vcvtq_s32_f32(n), vdupq_n_s32(127));
    const float32x4_t p = poly6(kExp2, vsubq_f32(x, n));
    return vmulq_f32(p, vreinterpretq_f32_s32(vshlq_n_s32(e, 23)));
}

inline float32x4_t fast_exp(float32x4_t x) {
    x = clamp(x, kExpClamp);
    const float32x4_t n = vrndmq_f32(vmulq_n_f32(x, kLog2e));
    float32x4_t r = vfmsq_f32(x, n, vdupq_n_f32(kLn2Hi));
    r = vfmsq_f32(r, n, vdupq_n_f32(kLn2Lo));
    return scale_pow2(poly6(kExp, r), n);
}

} // namespace
} // namespace dd::cpu::vexp
