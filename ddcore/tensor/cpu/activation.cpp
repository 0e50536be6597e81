// activation() and swiglu(): the scalar reference loops, and the dispatch to the SIMD ones.
#include <cmath>

#include "activation_impl.h"
#include "kernels.h"

namespace dd::cpu {
namespace {

inline float sigmoidf(float v) { return 1.0f / (1.0f + std::exp(-v)); }

template <class F>
void map(const float* x, float* y, int64_t n, F f) {
    for (int64_t i = 0; i < n; ++i) y[i] = f(x[i]);
}

void scalar_run(Activation f, const float* x, float* y, int64_t n) {
    switch (f) {
    case Activation::Gelu: return map(x, y, n, [](float v) { return 0.5f * v * (1.0f + std::erf(v * 0.70710678118654752f)); });
    case Activation::Relu: return map(x, y, n, [](float v) { return v <= 0.0f ? 0.0f : v; });  // NaN stays NaN, as in PyTorch
    case Activation::Silu: return map(x, y, n, [](float v) { return v * sigmoidf(v); });
    case Activation::Exp: return map(x, y, n, [](float v) { return std::exp(v); });
    case Activation::ExpP1: return map(x, y, n, [](float v) { return std::exp(v) + 1.0f; });
    case Activation::Sigmoid: return map(x, y, n, sigmoidf);
    }
}

void scalar_swiglu(const float* gate, const float* up, float* y, int64_t n) {
    for (int64_t i = 0; i < n; ++i) y[i] = gate[i] * sigmoidf(gate[i]) * up[i];
}

const act::Table& active_table() {
    static const act::Table scalar{scalar_run, scalar_swiglu};
    switch (active_isa()) {
#if defined(DD_ARCH_X86)
    case Isa::Avx512: return act::table_avx512();
    case Isa::Avx2: return act::table_avx2();
#endif
#if defined(DD_ARCH_ARM64)
    case Isa::Neon: return act::table_neon();
#endif
    default: return scalar;
    }
}

} // namespace

void activation(Activation f, const float* x, float* y, int64_t n) { active_table().run(f, x, y, n); }

void swiglu(const float* gate, const float* up, float* y, int64_t n) { active_table().swiglu(gate, up, y, n); }

} // namespace dd::cpu
