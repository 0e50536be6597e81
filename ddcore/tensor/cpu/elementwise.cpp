// Elementwise node runners, per row and in parallel over rows. Activations and SwiGLU go
// through the SIMD loops of activation.cpp (std::erf / std::exp per element cost 5-20 ns, as
// much as the matmul before them); the rest are packed loops the compiler vectorises.
#include <algorithm>

#include "../error.h"
#include "kernels.h"
#include "node_ops.h"

namespace dd::cpu {

// Calls fn(dst_row, i1, i2, i3) for every row of t, in parallel.
template <class Fn>
static void for_each_row(Tensor* t, Fn fn) {
    const int64_t rows = t->nrows();
#pragma omp parallel for schedule(static)
    for (int64_t r = 0; r < rows; ++r) {
        const int64_t i1 = r % t->ne[1], i2 = (r / t->ne[1]) % t->ne[2], i3 = r / (t->ne[1] * t->ne[2]);
        fn(t->f32() + r * t->ne[0], i1, i2, i3);
    }
}

void run_unary(Tensor* t) {
    static_assert(int(UnaryOp::Gelu) == int(Activation::Gelu) && int(UnaryOp::Sigmoid) == int(Activation::Sigmoid));
    const Activation f = Activation(t->ip[0]);
    if (t->ip[0] < 0 || t->ip[0] > int(Activation::Sigmoid)) fail("internal error: unknown unary op %d", t->ip[0]);
    const Tensor* x = t->src[0];
    const int64_t n = t->ne[0];
    const int64_t step = int64_t(x->nb[0] / sizeof(float));
    for_each_row(t, [&](float* d, int64_t i1, int64_t i2, int64_t i3) {
        const float* s = at(x, 0, i1, i2, i3);
        if (step == 1) return activation(f, s, d, n);
        for (int64_t i = 0; i < n; ++i) d[i] = s[i * step];  // gather, then in place
        activation(f, d, d, n);
    });
}

template <class F>
static void map_binary(Tensor* t, F f) {
    const Tensor* a = t->src[0];
    const Tensor* b = t->src[1];
    const int64_t n = t->ne[0];
    const int64_t sa = int64_t(a->nb[0] / sizeof(float));
    const int64_t sb = b->ne[0] == 1 ? 0 : int64_t(b->nb[0] / sizeof(float));
    for_each_row(t, [&](float* d, int64_t i1, int64_t i2, int64_t i3) {
        const float* pa = at(a, 0, i1, i2, i3);
        const float* pb = at(b, 0, b->ne[1] == 1 ? 0 : i1, b->ne[2] == 1 ? 0 : i2, b->ne[3] == 1 ? 0 : i3);
        if (sa == 1 && sb == 1) {
            for (int64_t i = 0; i < n; ++i) d[i] = f(pa[i], pb[i]);
        } else {
            for (int64_t i = 0; i < n; ++i) d[i] = f(pa[i * sa], pb[i * sb]);
        }
    });
}

void run_binary(Tensor* t) {
    switch (BinaryOp(t->ip[0])) {
    case BinaryOp::Add: return map_binary(t, [](float x, float y) { return x + y; });
    case BinaryOp::Sub: return map_binary(t, [](float x, float y) { return x - y; });
    case BinaryOp::Mul: return map_binary(t, [](float x, float y) { return x * y; });
    case BinaryOp::Div: return map_binary(t, [](float x, float y) { return x / y; });
    }
    fail("internal error: unknown binary op %d", t->ip[0]);
}

void run_affine(Tensor* t) {
    const Tensor* x = t->src[0];
    const float s = t->fp[0], b = t->fp[1];
    const int64_t n = t->ne[0], step = int64_t(x->nb[0] / sizeof(float));
    for_each_row(t, [&](float* d, int64_t i1, int64_t i2, int64_t i3) {
        const float* p = at(x, 0, i1, i2, i3);
        for (int64_t i = 0; i < n; ++i) d[i] = p[i * step] * s + b;
    });
}

void run_swiglu(Tensor* t) {
    const Tensor* x = t->src[0];
    const int64_t h = t->ne[0];
    const int64_t step = int64_t(x->nb[0] / sizeof(float));
    for_each_row(t, [&](float* d, int64_t i1, int64_t i2, int64_t i3) {
        const float* s = at(x, 0, i1, i2, i3);
        if (step == 1) return swiglu(s, s + h, d, h);
        // Strided: gather the gate into d and the other half into a stack buffer, in pieces.
        for (int64_t i0 = 0; i0 < h; i0 += 256) {
            float up[256];
            const int64_t m = std::min<int64_t>(256, h - i0);
            for (int64_t i = 0; i < m; ++i) {
                d[i0 + i] = s[(i0 + i) * step];
                up[i] = s[(i0 + i + h) * step];
            }
            swiglu(d + i0, up, d + i0, m);
        }
    });
}

} // namespace dd::cpu
