// Activation functions over float arrays, written once over a SIMD traits type V and
// instantiated by each ISA file (activation_avx2.cpp, activation_avx512.cpp,
// activation_neon.cpp). The scalar loops in activation.cpp are the reference.
//   erf: Abramowitz & Stegun 7.1.26, |error| < 1.5e-7 (the formula PyTorch's vectorised CPU
//   GELU uses), so GELU's error is below 1e-7 of max(|x|, 1); exp: vexp's ~1 ulp fast_exp.
// V must provide: vec, W (lanes), and static loadu, storeu, set1, add, sub, mul, div, fma,
// abs, copysign (magnitude of a, sign of b), relu (NaN -> 0, like the scalar loop) and exp.
#pragma once
#include <cstdint>
#include <cstring>

#include "kernels.h"

namespace dd::cpu::act {

template <class V>
struct Activations {
    using vec = typename V::vec;

    static vec sigmoid(vec x) {
        const vec one = V::set1(1.0f);
        return V::div(one, V::add(one, V::exp(V::sub(V::set1(0.0f), x))));
    }
    static vec erf(vec x) {
        const vec a = V::abs(x), one = V::set1(1.0f);
        const vec t = V::div(one, V::fma(V::set1(0.3275911f), a, one));
        vec p = V::fma(V::set1(1.061405429f), t, V::set1(-1.453152027f));
        p = V::fma(p, t, V::set1(1.421413741f));
        p = V::fma(p, t, V::set1(-0.284496736f));
        p = V::fma(p, t, V::set1(0.254829592f));
        p = V::mul(p, t);
        const vec e = V::exp(V::sub(V::set1(0.0f), V::mul(a, a)));
        return V::copysign(V::sub(one, V::mul(p, e)), x);
    }
    static vec apply(Activation f, vec x) {
        switch (f) {
        case Activation::Gelu:
            return V::mul(V::mul(V::set1(0.5f), x), V::add(V::set1(1.0f), erf(V::mul(x, V::set1(0.70710678118654752f)))));
        case Activation::Relu: return V::relu(x);
        case Activation::Silu: return V::mul(x, sigmoid(x));
        case Activation::Exp: return V::exp(x);
        case Activation::ExpP1: return V::add(V::exp(x), V::set1(1.0f));
        case Activation::Sigmoid: return sigmoid(x);
        }
        return x;
    }

    // y = f(x); y may equal x. The tail goes through a small buffer.
    static void run(Activation f, const float* x, float* y, int64_t n) {
        int64_t i = 0;
        // One switch per array, not per vector: a loop per function.
        auto loop = [&](auto fn) {
            for (; i + V::W <= n; i += V::W) V::storeu(y + i, fn(V::loadu(x + i)));
            if (i < n) {
                float buf[V::W] = {};
                std::memcpy(buf, x + i, size_t(n - i) * sizeof(float));
                V::storeu(buf, fn(V::loadu(buf)));
                std::memcpy(y + i, buf, size_t(n - i) * sizeof(float));
            }
        };
        switch (f) {
        case Activation::Gelu: return loop([](vec v) { return apply(Activation::Gelu, v); });
        case Activation::Relu: return loop([](vec v) { return V::relu(v); });
        case Activation::Silu: return loop([](vec v) { return apply(Activation::Silu, v); });
        case Activation::Exp: return loop([](vec v) { return V::exp(v); });
        case Activation::ExpP1: return loop([](vec v) { return apply(Activation::ExpP1, v); });
        case Activation::Sigmoid: return loop([](vec v) { return sigmoid(v); });
        }
    }

    // y = silu(gate) * up, as the scalar loop rounds it: (g * sigmoid(g)) * u.
    static void swiglu(const float* gate, const float* up, float* y, int64_t n) {
        int64_t i = 0;
        for (; i + V::W <= n; i += V::W) {
            const vec g = V::loadu(gate + i);
            V::storeu(y + i, V::mul(V::mul(g, sigmoid(g)), V::loadu(up + i)));
        }
        if (i < n) {
            float g[V::W] = {}, u[V::W] = {};
            std::memcpy(g, gate + i, size_t(n - i) * sizeof(float));
            std::memcpy(u, up + i, size_t(n - i) * sizeof(float));
            swiglu(g, u, g, V::W);
            std::memcpy(y + i, g, size_t(n - i) * sizeof(float));
        }
    }
};

} // namespace dd::cpu::act
