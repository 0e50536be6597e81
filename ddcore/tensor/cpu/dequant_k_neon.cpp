// NEON K-quant dequantizers (dequant_k.h): 16 codes per vector, widened to f32 4 at a time,
// then y = (d*sc) * q - (dmin*m) exactly as the scalar code rounds it.
#include <arm_neon.h>

#include <type_traits>

#include "../quant.h"
#include "dequant_k.h"

namespace dd::cpu::dequant_k {
namespace {

// y[0..16) = d * codes - m for 16 unsigned byte codes.
inline void store16(float* y, uint8x16_t codes, float d, float m) {
    const float32x4_t vd = vdupq_n_f32(d), vm = vdupq_n_f32(m);
    const uint16x8_t h[2] = {vmovl_u8(vget_low_u8(codes)), vmovl_u8(vget_high_u8(codes))};
    for (int i = 0; i < 4; ++i) {
        const uint16x4_t q = (i & 1) ? vget_high_u16(h[i / 2]) : vget_low_u16(h[i / 2]);
        const float32x4_t f = vcvtq_f32_u32(vmovl_u16(q));
        vst1q_f32(y + 4 * i, vsubq_f32(vmulq_f32(f, vd), vm));
    }
}

// y[0..16) = s * (codes - 32), one scale for the 16 values.
inline void store16_q6(float* y, uint8x16_t codes, float s) {
    const int8x16_t q = vsubq_s8(vreinterpretq_s8_u8(codes), vdupq_n_s8(32));
    const int16x8_t h[2] = {vmovl_s8(vget_low_s8(q)), vmovl_s8(vget_high_s8(q))};
    const float32x4_t vs = vdupq_n_f32(s);
    for (int i = 0; i < 4; ++i) {
        const int16x4_t v = (i & 1) ? vget_high_s16(h[i / 2]) : vget_low_s16(h[i / 2]);
        vst1q_f32(y + 4 * i, vmulq_f32(vs, vcvtq_f32_s32(vmovl_s16(v))));
    }
}

template <bool Five>
void q45_k(const void* src, float* y, int64_t n) {
    using Block = std::conditional_t<Five, BlockQ5_K, BlockQ4_K>;
    const auto* x = static_cast<const Block*>(src);
    const uint8x16_t low4 = vdupq_n_u8(0x0F);
    for (int64_t b = 0; b < n / QK_K; ++b) {
        const float d = fp16_to_fp32(x[b].d), dmin = fp16_to_fp32(x[b].dmin);
        for (int g = 0; g < 4; ++g, y += 64) {
            uint8_t sc, m;
            scale_min(2 * g, x[b].scales, &sc, &m);
            const float d1 = d * sc, m1 = dmin * m;
            scale_min(2 * g + 1, x[b].scales, &sc, &m);
            const float d2 = d * sc, m2 = dmin * m;
            for (int half = 0; half < 2; ++half) {
                const uint8x16_t q = vld1q_u8(x[b].qs + 32 * g + 16 * half);
                uint8x16_t lo = vandq_u8(q, low4), hi = vshrq_n_u8(q, 4);
                if constexpr (Five) {
                    const uint8x16_t qh = vld1q_u8(x[b].qh + 16 * half);
                    // bit 2g (low codes) and 2g+1 (high codes) of qh, moved to bit 4
                    lo = vorrq_u8(lo, vandq_u8(vtstq_u8(qh, vdupq_n_u8(uint8_t(1u << (2 * g)))), vdupq_n_u8(16)));
                    hi = vorrq_u8(hi, vandq_u8(vtstq_u8(qh, vdupq_n_u8(uint8_t(2u << (2 * g)))), vdupq_n_u8(16)));
                }
                store16(y + 16 * half, lo, d1, m1);
                store16(y + 32 + 16 * half, hi, d2, m2);
            }
        }
    }
}

void q6_k(const void* src, float* y, int64_t n) {
    const auto* x = static_cast<const BlockQ6_K*>(src);
    const uint8x16_t low4 = vdupq_n_u8(0x0F), low2 = vdupq_n_u8(3);
    for (int64_t b = 0; b < n / QK_K; ++b) {
        const float d = fp16_to_fp32(x[b].d);
        for (int h = 0; h < 2; ++h, y += 128) {
            const int8_t* sc = x[b].scales + 8 * h;
            for (int half = 0; half < 2; ++half) {  // l in [16 half, 16 half + 16)
                const int o = 16 * half;
                const uint8x16_t l0 = vld1q_u8(x[b].ql + 64 * h + o), l1 = vld1q_u8(x[b].ql + 64 * h + 32 + o);
                const uint8x16_t qh = vld1q_u8(x[b].qh + 32 * h + o);
                const uint8x16_t t0 = vshlq_n_u8(vandq_u8(qh, low2), 4);
                const uint8x16_t t1 = vshlq_n_u8(vandq_u8(vshrq_n_u8(qh, 2), low2), 4);
                const uint8x16_t t2 = vshlq_n_u8(vandq_u8(vshrq_n_u8(qh, 4), low2), 4);
                const uint8x16_t t3 = vshlq_n_u8(vshrq_n_u8(qh, 6), 4);
                store16_q6(y + o, vorrq_u8(vandq_u8(l0, low4), t0), d * sc[half]);
                store16_q6(y + 32 + o, vorrq_u8(vandq_u8(l1, low4), t1), d * sc[2 + half]);
                store16_q6(y + 64 + o, vorrq_u8(vshrq_n_u8(l0, 4), t2), d * sc[4 + half]);
                store16_q6(y + 96 + o, vorrq_u8(vshrq_n_u8(l1, 4), t3), d * sc[6 + half]);
            }
        }
    }
}

} // namespace

Table table_neon() { return Table{q45_k<false>, q45_k<true>, q6_k}; }

} // namespace dd::cpu::dequant_k
