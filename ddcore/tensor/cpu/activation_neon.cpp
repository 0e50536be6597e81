// NEON activations: the shared loops (activation_simd.h) on 4-float vectors.
#include "activation_impl.h"
#include "activation_simd.h"
#include "vexp_neon.h"

namespace dd::cpu::act {
namespace {

struct Neon {
    using vec = float32x4_t;
    static constexpr int W = 4;
    static vec loadu(const float* p) { return vld1q_f32(p); }
    static void storeu(float* p, vec x) { vst1q_f32(p, x); }
    static vec set1(float v) { return vdupq_n_f32(v); }
    static vec add(vec a, vec b) { return vaddq_f32(a, b); }
    static vec sub(vec a, vec b) { return vsubq_f32(a, b); }
    static vec mul(vec a, vec b) { return vmulq_f32(a, b); }
    static vec div(vec a, vec b) { return vdivq_f32(a, b); }
    static vec fma(vec a, vec b, vec c) { return vfmaq_f32(c, a, b); }
    static vec abs(vec a) { return vabsq_f32(a); }
    static vec copysign(vec a, vec b) { return vbslq_f32(vdupq_n_u32(0x80000000u), b, a); }
    // 0 where x <= 0; NaN compares false and stays NaN, as in the scalar loop and PyTorch.
    static vec relu(vec x) { return vbslq_f32(vcleq_f32(x, vdupq_n_f32(0.0f)), vdupq_n_f32(0.0f), x); }
    static vec exp(vec x) { return vexp::fast_exp(x); }
};

} // namespace

const Table& table_neon() {
    static const Table t{Activations<Neon>::run, Activations<Neon>::swiglu};
    return t;
}

} // namespace dd::cpu::act
