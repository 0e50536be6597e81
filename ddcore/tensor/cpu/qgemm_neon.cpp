// NEON int8 micro-kernel (qgemm.h), baseline AArch64 (no dotprod extension needed): a weight
// vector holds 4 consecutive k of 4 columns; against 4 broadcast activation codes, two widening
// multiplies (vmull_s8) give int16 products, a pairwise add leaves one int16 per column and
// k pair (|sum| <= 2 * 128 * 127 < 2^15), and vpadalq adds those into 4 int32 column sums.
// Per sub-block the sums are scaled into f32 accumulators as in the AVX2 kernel.
#include <arm_neon.h>

#include <cstring>
#include <utility>

#include "qgemm.h"

namespace dd::cpu::qgemm {
namespace {

constexpr int kWidth = 4, kMr = 4, kGr = 2;

template <int R, int G, int S, bool Signed>
void tile_fixed(const Tile& t) {
    constexpr int64_t kSubBytes = S * kWidth + 8 * kWidth;
    float32x4_t acc[R][G];
    for (int r = 0; r < R; ++r)
        for (int g = 0; g < G; ++g) acc[r][g] = vdupq_n_f32(0.0f);

    const uint8_t* ws = t.w;
    for (int64_t s = 0; s < t.nsub; ++s, ws += kSubBytes) {
        int32x4_t sum[R][G];
        for (int r = 0; r < R; ++r)
            for (int g = 0; g < G; ++g) sum[r][g] = vdupq_n_s32(0);
        const int8_t* a = t.a.q + s * S;
        for (int step = 0; step < S / 4; ++step) {
            int8x16_t wv[G];
            for (int g = 0; g < G; ++g) wv[g] = vld1q_s8(reinterpret_cast<const int8_t*>(ws + g * t.group_bytes + step * 16));
            for (int r = 0; r < R; ++r) {
                int32_t v;
                std::memcpy(&v, a + r * t.a.ldq + step * 4, 4);
                const int8x16_t av = vreinterpretq_s8_s32(vdupq_n_s32(v));
                for (int g = 0; g < G; ++g) {
                    const int16x8_t lo = vmull_s8(vget_low_s8(wv[g]), vget_low_s8(av));
                    const int16x8_t hi = vmull_high_s8(wv[g], av);
                    sum[r][g] = vpadalq_s16(sum[r][g], vpaddq_s16(lo, hi));
                }
            }
        }
        for (int g = 0; g < G; ++g) {
            const auto* f = reinterpret_cast<const float*>(ws + g * t.group_bytes + S * kWidth);
            const float32x4_t dw = vld1q_f32(f), cw = vld1q_f32(f + kWidth);
            for (int r = 0; r < R; ++r) {
                const float* sa = t.a.s + r * t.a.lds + 2 * s;
                acc[r][g] = vfmaq_f32(acc[r][g], vcvtq_f32_s32(sum[r][g]), vmulq_n_f32(dw, sa[0]));
                if (!Signed) acc[r][g] = vfmaq_n_f32(acc[r][g], cw, sa[1]);
            }
        }
    }

    float bias[G * kWidth] = {};
    if (t.bias) std::memcpy(bias, t.bias, sizeof(float) * size_t(t.cols));
    for (int r = 0; r < R; ++r) {
        float out[G * kWidth];
        for (int g = 0; g < G; ++g) vst1q_f32(out + g * kWidth, vaddq_f32(acc[r][g], vld1q_f32(bias + g * kWidth)));
        std::memcpy(t.y + r * t.ldy, out, sizeof(float) * size_t(t.cols));
    }
}

// Row counts below mr get their own instantiations (compile-time loop bounds).
template <int S, bool Signed, int... R>
void tile_rows(const Tile& t, std::integer_sequence<int, R...>) {
    static constexpr void (*fns[])(const Tile&) = {tile_fixed<R + 1, kGr, S, Signed>...};
    fns[t.rows - 1](t);
}

void tile(const Tile& t, int sub, bool signed_q) {
    constexpr auto rows = std::make_integer_sequence<int, kMr>{};
    if (sub == 16) return tile_rows<16, false>(t, rows);
    return signed_q ? tile_rows<32, true>(t, rows) : tile_rows<32, false>(t, rows);
}

} // namespace

Kernel kernel_neon() { return Kernel{kWidth, kMr, kGr, tile, "neon"}; }

} // namespace dd::cpu::qgemm
