#include "pipeline/lidar_prompt.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "pipeline/masked_resize.h"
#include "tensor/error.h"

namespace dd {

namespace {

// PyTorch's linear-interpolation taps for one axis (align_corners = False, no scale given):
// ratio = in/out in float32, src = ratio·(dst + 0.5) − 0.5 clamped at 0 in double (PyTorch's
// acc_type of float), the weights stored as float32.
struct Taps {
    std::vector<int> i0, i1;
    std::vector<float> l0, l1;
};

Taps linear_taps(int in, int out) {
    Taps t;
    t.i0.resize(out), t.i1.resize(out), t.l0.resize(out), t.l1.resize(out);
    const float ratio = float(in) / float(out);
    for (int d = 0; d < out; ++d) {
        if (in == out) {  // PyTorch copies: weights (1, 0)
            t.i0[d] = t.i1[d] = d, t.l0[d] = 1.0f, t.l1[d] = 0.0f;
            continue;
        }
        const double src = std::max(double(ratio) * (d + 0.5) - 0.5, 0.0);
        const int i0 = std::min(int(src), in - 1);
        const float l1 = float(std::min(std::max(src - i0, 0.0), 1.0));
        t.i0[d] = i0;
        t.i1[d] = i0 + (i0 < in - 1 ? 1 : 0);
        t.l1[d] = l1;
        t.l0[d] = 1.0f - l1;
    }
    return t;
}

} // namespace

void bilinear_resize(const float* in, int in_h, int in_w, float* out, int out_h, int out_w) {
    const Taps ty = linear_taps(in_h, out_h), tx = linear_taps(in_w, out_w);
    for (int y = 0; y < out_h; ++y) {
        const float* r0 = in + size_t(ty.i0[y]) * in_w;
        const float* r1 = in + size_t(ty.i1[y]) * in_w;
        for (int x = 0; x < out_w; ++x) {
            // Separable like PyTorch's generic kernel: rows outer, columns inner.
            const float a = r0[tx.i0[x]] * tx.l0[x] + r0[tx.i1[x]] * tx.l1[x];
            const float b = r1[tx.i0[x]] * tx.l0[x] + r1[tx.i1[x]] * tx.l1[x];
            out[size_t(y) * out_w + x] = a * ty.l0[y] + b * ty.l1[y];
        }
    }
}

void build_lidar_prompt(const float* sparse, int frames, int views, int height, int width, float* out) {
    if (frames <= 0 || views <= 0)
        fail("LiDAR prompt: need at least one frame and one view (got %d frames x %d views)", frames, views);
    if ((height >> (kPromptLevels - 1)) < 1 || (width >> (kPromptLevels - 1)) < 1)
        fail("LiDAR prompt: image %dx%d is too small for %d levels (needs at least %dx%d)", height, width,
             kPromptLevels, 1 << (kPromptLevels - 1), 1 << (kPromptLevels - 1));
    if (int64_t(height) * width > INT32_MAX) fail("LiDAR prompt: image %dx%d is too large", height, width);
    const size_t hw = size_t(height) * width;

    // Per-frame mean of the valid depths of all its views (double sum: stable at full size).
    std::vector<float> mean(frames);
    for (int t = 0; t < frames; ++t) {
        double sum = 0;
        int64_t count = 0;
        for (size_t k = 0; k < views * hw; ++k) {
            const float v = sparse[size_t(t) * views * hw + k];
            if (v > 0) sum += v, ++count;
        }
        if (count == 0)
            fail("LiDAR prompt: frame %d has no LiDAR point in any of its %d views, so its depths cannot be "
                 "normalised; give every frame some LiDAR returns or run without the prompt",
                 t, views);
        mean[t] = float(sum / double(count));
    }

    const int n_images = frames * views;
#pragma omp parallel for schedule(dynamic, 1)
    for (int s = 0; s < n_images; ++s) {
        const float* sp = sparse + size_t(s) * hw;
        float* o = out + size_t(s) * kPromptChannels * hw;
        float* d0 = o;
        float* m0 = o + size_t(kPromptLevels) * hw;
        std::vector<uint8_t> mask(hw);
        const float mu = mean[s / views];
        for (size_t k = 0; k < hw; ++k) {
            mask[k] = sp[k] > 0;
            d0[k] = sp[k] / mu;
            m0[k] = mask[k] ? 1.0f : 0.0f;
        }
        std::vector<float> low_d, low_m;
        for (int l = 1; l < kPromptLevels; ++l) {
            const int lh = height >> l, lw = width >> l;
            const MaskedResize r = masked_nearest_resize(mask.data(), height, width, lh, lw);
            low_d.resize(size_t(lh) * lw), low_m.resize(size_t(lh) * lw);
            r.gather(d0, low_d.data());
            for (size_t k = 0; k < low_m.size(); ++k) low_m[k] = r.valid[k] ? 1.0f : 0.0f;
            bilinear_resize(low_d.data(), lh, lw, o + size_t(l) * hw, height, width);
            bilinear_resize(low_m.data(), lh, lw, o + size_t(kPromptLevels + l) * hw, height, width);
        }
    }
}

std::vector<float> build_lidar_prompt(const float* sparse, int frames, int views, int height, int width) {
    std::vector<float> out(size_t(frames > 0 ? frames : 0) * (views > 0 ? views : 0) * kPromptChannels *
                           size_t(height > 0 ? height : 0) * (width > 0 ? width : 0));
    build_lidar_prompt(sparse, frames, views, height, width, out.data());
    return out;
}

} // namespace dd
