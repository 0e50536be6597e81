// LayerNorm and 2-D rotary position embedding node runners.
#include <cmath>
#include <vector>

#include "node_ops.h"

namespace dd::cpu {

void run_layer_norm(Tensor* t) {
    const Tensor* x = t->src[0];
    const float* w = t->src[1] ? t->src[1]->f32() : nullptr;
    const float* b = t->src[2] ? t->src[2]->f32() : nullptr;
    const float eps = t->fp[0];
    const int64_t n = t->ne[0], rows = t->nrows();
#pragma omp parallel for schedule(static)
    for (int64_t r = 0; r < rows; ++r) {
        const int64_t i1 = r % t->ne[1], i2 = (r / t->ne[1]) % t->ne[2], i3 = r / (t->ne[1] * t->ne[2]);
        const float* s = at(x, 0, i1, i2, i3);
        float* d = t->f32() + r * n;
        // Two passes in double: exact enough that the fixtures' 1e-4 budget goes elsewhere.
        double mean = 0;
        for (int64_t i = 0; i < n; ++i) mean += s[i];
        mean /= double(n);
        double var = 0;
        for (int64_t i = 0; i < n; ++i) var += (s[i] - mean) * (s[i] - mean);
        var /= double(n);
        const float inv = float(1.0 / std::sqrt(var + double(eps)));
        const float m = float(mean);
        for (int64_t i = 0; i < n; ++i) {
            float v = (s[i] - m) * inv;
            if (w) v *= w[i];
            if (b) v += b[i];
            d[i] = v;
        }
    }
}

void run_rope2d(Tensor* t) {
    const Tensor* x = t->src[0];
    const int64_t D = t->ne[0], half = D / 2, q = D / 4;
    const float base = t->fp[0];
    // Frequencies as the reference computes them in fp32: 1 / base^(2j / half).
    std::vector<float> freq(static_cast<size_t>(q));
    for (int64_t j = 0; j < q; ++j) freq[size_t(j)] = 1.0f / std::pow(base, float(2 * j) / float(half));
    const int32_t* pos = t->table;
    const int64_t rows = t->nrows();
#pragma omp parallel for schedule(static)
    for (int64_t r = 0; r < rows; ++r) {
        const int64_t i1 = r % t->ne[1], i2 = (r / t->ne[1]) % t->ne[2], i3 = r / (t->ne[1] * t->ne[2]);
        const float* s = at(x, 0, i1, i2, i3);
        float* d = t->f32() + r * D;
        for (int part = 0; part < 2; ++part) {  // part 0: row (y), part 1: column (x)
            const float p = float(pos[2 * i2 + part]);
            const float* h = s + part * half;
            float* o = d + part * half;
            for (int64_t j = 0; j < q; ++j) {
                const float ang = p * freq[size_t(j)];
                const float c = std::cos(ang), sn = std::sin(ang);
                o[j] = h[j] * c - h[j + q] * sn;
                o[j + q] = h[j + q] * c + h[j] * sn;
            }
        }
    }
}

} // namespace dd::cpu
