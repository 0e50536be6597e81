// NEON micro-kernel: 8 rows x 12 columns in 24 q-register accumulators (of 32), with three B
// vectors and the A values used through by-scalar FMAs.
#include <arm_neon.h>

#include <utility>

#include "matmul_kernel.h"

namespace dd::cpu::gemm {
namespace {

constexpr int kMr = 8, kNr = 12;

// Indirect: B rows through t.b_offsets; a template flag so the k loop has no branch.
template <int Rows, bool Indirect>
void tile_rows(const TileArgs& t) {
    float* const c = t.c;
    const int64_t ldc = t.ldc;
    float32x4_t c0[Rows], c1[Rows], c2[Rows];
    if (t.accumulate) {
#pragma GCC unroll 8
        for (int i = 0; i < Rows; ++i) {
            c0[i] = vld1q_f32(c + i * ldc);
            c1[i] = vld1q_f32(c + i * ldc + 4);
            c2[i] = vld1q_f32(c + i * ldc + 8);
        }
    } else {
        const float32x4_t zero = vdupq_n_f32(0.0f);
        const float32x4_t i0 = t.col_init ? vld1q_f32(t.col_init) : zero;
        const float32x4_t i1 = t.col_init ? vld1q_f32(t.col_init + 4) : zero;
        const float32x4_t i2 = t.col_init ? vld1q_f32(t.col_init + 8) : zero;
#pragma GCC unroll 8
        for (int i = 0; i < Rows; ++i) {
            const float32x4_t r = vdupq_n_f32(t.row_init ? t.row_init[i] : 0.0f);
            c0[i] = vaddq_f32(i0, r);
            c1[i] = vaddq_f32(i1, r);
            c2[i] = vaddq_f32(i2, r);
        }
    }
    const float* a = t.a;
    const int64_t* off = t.b_offsets;
    for (int64_t k = 0; k < t.kc; ++k, a += Rows) {
        const float* b = t.b + (Indirect ? off[k] : k * kNr);
        const float32x4_t b0 = vld1q_f32(b), b1 = vld1q_f32(b + 4), b2 = vld1q_f32(b + 8);
#pragma GCC unroll 8
        for (int i = 0; i < Rows; ++i) {
            c0[i] = vfmaq_n_f32(c0[i], b0, a[i]);
            c1[i] = vfmaq_n_f32(c1[i], b1, a[i]);
            c2[i] = vfmaq_n_f32(c2[i], b2, a[i]);
        }
    }
#pragma GCC unroll 8
    for (int i = 0; i < Rows; ++i) {
        vst1q_f32(c + i * ldc, c0[i]);
        vst1q_f32(c + i * ldc + 4, c1[i]);
        vst1q_f32(c + i * ldc + 8, c2[i]);
    }
}

template <int... R>
TileFn pick(const TileArgs& t, std::integer_sequence<int, R...>) {
    static constexpr TileFn packed[] = {tile_rows<R + 1, false>...};
    static constexpr TileFn indirect[] = {tile_rows<R + 1, true>...};
    return (t.b_offsets ? indirect : packed)[t.rows - 1];
}

void tile(const TileArgs& t) { pick(t, std::make_integer_sequence<int, kMr>{})(t); }

float dot(const float* a, const float* b, int64_t n) {
    float32x4_t s0 = vdupq_n_f32(0.0f), s1 = s0, s2 = s0, s3 = s0;
    int64_t i = 0;
    for (; i + 16 <= n; i += 16) {
        s0 = vfmaq_f32(s0, vld1q_f32(a + i), vld1q_f32(b + i));
        s1 = vfmaq_f32(s1, vld1q_f32(a + i + 4), vld1q_f32(b + i + 4));
        s2 = vfmaq_f32(s2, vld1q_f32(a + i + 8), vld1q_f32(b + i + 8));
        s3 = vfmaq_f32(s3, vld1q_f32(a + i + 12), vld1q_f32(b + i + 12));
    }
    for (; i + 4 <= n; i += 4) s0 = vfmaq_f32(s0, vld1q_f32(a + i), vld1q_f32(b + i));
    float s = vaddvq_f32(vaddq_f32(vaddq_f32(s0, s1), vaddq_f32(s2, s3)));
    for (; i < n; ++i) s += a[i] * b[i];
    return s;
}

} // namespace

Kernel kernel_neon() { return Kernel{kMr, kNr, 128, 256, 3072, 384, 256, tile, dot}; }

} // namespace dd::cpu::gemm
