// Elementwise node runners. Loops are per row with a packed inner loop the compiler
// vectorises; these ops are memory-bound and well under 1 % of the model's FLOPs.
#include <cmath>

#include "../error.h"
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

template <class F>
static void map_unary(Tensor* t, F f) {
    const Tensor* x = t->src[0];
    const int64_t n = t->ne[0];
    const int64_t step = int64_t(x->nb[0] / sizeof(float));
    for_each_row(t, [&](float* d, int64_t i1, int64_t i2, int64_t i3) {
        const float* s = at(x, 0, i1, i2, i3);
        if (step == 1) {
            for (int64_t i = 0; i < n; ++i) d[i] = f(s[i]);
        } else {
            for (int64_t i = 0; i < n; ++i) d[i] = f(s[i * step]);
        }
    });
}

static inline float sigmoidf(float v) { return 1.0f / (1.0f + std::exp(-v)); }

void run_unary(Tensor* t) {
    switch (UnaryOp(t->ip[0])) {
    case UnaryOp::Gelu: return map_unary(t, [](float v) { return 0.5f * v * (1.0f + std::erf(v * 0.70710678118654752f)); });
    case UnaryOp::Relu: return map_unary(t, [](float v) { return v > 0.0f ? v : 0.0f; });
    case UnaryOp::Silu: return map_unary(t, [](float v) { return v * sigmoidf(v); });
    case UnaryOp::Exp: return map_unary(t, [](float v) { return std::exp(v); });
    case UnaryOp::ExpP1: return map_unary(t, [](float v) { return std::exp(v) + 1.0f; });
    case UnaryOp::Sigmoid: return map_unary(t, sigmoidf);
    }
    fail("internal error: unknown unary op %d", t->ip[0]);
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
    const float s = t->fp[0], b = t->fp[1];
    map_unary(t, [s, b](float v) { return v * s + b; });
}

void run_swiglu(Tensor* t) {
    const Tensor* x = t->src[0];
    const int64_t h = t->ne[0];
    const int64_t step = int64_t(x->nb[0] / sizeof(float));
    for_each_row(t, [&](float* d, int64_t i1, int64_t i2, int64_t i3) {
        const float* s = at(x, 0, i1, i2, i3);
        for (int64_t i = 0; i < h; ++i) {
            const float g = s[i * step];
            d[i] = g * sigmoidf(g) * s[(i + h) * step];
        }
    });
}

} // namespace dd::cpu
