// Resize node runner: bilinear (both align_corners conventions) and scale-factor bicubic, with
// PyTorch's coordinate maps computed in float as PyTorch's CPU kernels do.
#include <algorithm>
#include <cmath>
#include <vector>

#include "../error.h"
#include "node_ops.h"

namespace dd::cpu {

namespace {

struct Tap2 { int64_t i0, i1; float w1; };  // value = v[i0]·(1 − w1) + v[i1]·w1

std::vector<Tap2> bilinear_taps(int64_t in, int64_t out, bool align_corners) {
    std::vector<Tap2> taps(static_cast<size_t>(out));
    float scale = align_corners ? (out > 1 ? float(in - 1) / float(out - 1) : 0.0f) : float(in) / float(out);
    for (int64_t o = 0; o < out; ++o) {
        float src = align_corners ? scale * float(o) : std::max(0.0f, scale * (float(o) + 0.5f) - 0.5f);
        int64_t i0 = std::min(int64_t(src), in - 1);
        int64_t i1 = std::min(i0 + 1, in - 1);
        taps[size_t(o)] = {i0, i1, src - float(i0)};
    }
    return taps;
}

struct Tap4 { int64_t i[4]; float w[4]; };

float cubic_near(float x, float A) { return ((A + 2) * x - (A + 3)) * x * x + 1; }      // |x| <= 1
float cubic_far(float x, float A) { return ((A * x - 5 * A) * x + 8 * A) * x - 4 * A; }  // 1 < |x| < 2

std::vector<Tap4> bicubic_taps(int64_t in, int64_t out, float inv_scale) {
    const float A = -0.75f;
    std::vector<Tap4> taps(static_cast<size_t>(out));
    for (int64_t o = 0; o < out; ++o) {
        float src = inv_scale * (float(o) + 0.5f) - 0.5f;
        int64_t f = int64_t(std::floor(src));
        float t = src - float(f);
        Tap4& tp = taps[size_t(o)];
        tp.w[0] = cubic_far(t + 1.0f, A);
        tp.w[1] = cubic_near(t, A);
        tp.w[2] = cubic_near(1.0f - t, A);
        tp.w[3] = cubic_far(2.0f - t, A);
        for (int k = 0; k < 4; ++k) tp.i[k] = std::clamp<int64_t>(f - 1 + k, 0, in - 1);
    }
    return taps;
}

} // namespace

void run_resize(Tensor* t) {
    const Tensor* x = t->src[0];  // contiguous (W, H, C, N)
    const int64_t iw = x->ne[0], ih = x->ne[1], ow = t->ne[0], oh = t->ne[1];
    const int64_t planes = t->ne[2] * t->ne[3];
    const ResizeMode mode = ResizeMode(t->ip[0]);
    if (mode == ResizeMode::BicubicScale) {
        const auto tx = bicubic_taps(iw, ow, t->fp[0]);
        const auto ty = bicubic_taps(ih, oh, t->fp[1]);
#pragma omp parallel for schedule(static)
        for (int64_t p = 0; p < planes; ++p) {
            const float* src = x->f32() + p * iw * ih;
            float* dst = t->f32() + p * ow * oh;
            for (int64_t oy = 0; oy < oh; ++oy) {
                const Tap4& vy = ty[size_t(oy)];
                for (int64_t ox = 0; ox < ow; ++ox) {
                    const Tap4& vx = tx[size_t(ox)];
                    float rows[4];
                    for (int k = 0; k < 4; ++k) {
                        const float* r = src + vy.i[k] * iw;
                        rows[k] = r[vx.i[0]] * vx.w[0] + r[vx.i[1]] * vx.w[1] + r[vx.i[2]] * vx.w[2] + r[vx.i[3]] * vx.w[3];
                    }
                    dst[oy * ow + ox] = rows[0] * vy.w[0] + rows[1] * vy.w[1] + rows[2] * vy.w[2] + rows[3] * vy.w[3];
                }
            }
        }
        return;
    }
    const bool ac = mode == ResizeMode::BilinearAlignCorners;
    if (mode != ResizeMode::Bilinear && !ac) fail("internal error: unknown resize mode %d", t->ip[0]);
    const auto tx = bilinear_taps(iw, ow, ac);
    const auto ty = bilinear_taps(ih, oh, ac);
#pragma omp parallel for schedule(static)
    for (int64_t p = 0; p < planes; ++p) {
        const float* src = x->f32() + p * iw * ih;
        float* dst = t->f32() + p * ow * oh;
        for (int64_t oy = 0; oy < oh; ++oy) {
            const Tap2& vy = ty[size_t(oy)];
            const float* r0 = src + vy.i0 * iw;
            const float* r1 = src + vy.i1 * iw;
            const float wy1 = vy.w1, wy0 = 1.0f - vy.w1;
            for (int64_t ox = 0; ox < ow; ++ox) {
                const Tap2& vx = tx[size_t(ox)];
                const float wx1 = vx.w1, wx0 = 1.0f - vx.w1;
                dst[oy * ow + ox] = wy0 * (wx0 * r0[vx.i0] + wx1 * r0[vx.i1]) + wy1 * (wx0 * r1[vx.i0] + wx1 * r1[vx.i1]);
            }
        }
    }
}

} // namespace dd::cpu
