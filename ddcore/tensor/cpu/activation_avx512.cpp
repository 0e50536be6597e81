// AVX-512 activations: the shared loops (activation_simd.h) on 16-float vectors.
#include "activation_impl.h"
#include "activation_simd.h"
#include "vexp_avx512.h"

namespace dd::cpu::act {
namespace {

struct Avx512 {
    using vec = __m512;
    static constexpr int W = 16;
    static vec loadu(const float* p) { return _mm512_loadu_ps(p); }
    static void storeu(float* p, vec x) { _mm512_storeu_ps(p, x); }
    static vec set1(float v) { return _mm512_set1_ps(v); }
    static vec add(vec a, vec b) { return _mm512_add_ps(a, b); }
    static vec sub(vec a, vec b) { return _mm512_sub_ps(a, b); }
    static vec mul(vec a, vec b) { return _mm512_mul_ps(a, b); }
    static vec div(vec a, vec b) { return _mm512_div_ps(a, b); }
    static vec fma(vec a, vec b, vec c) { return _mm512_fmadd_ps(a, b, c); }
    static vec abs(vec a) { return _mm512_andnot_ps(_mm512_set1_ps(-0.0f), a); }
    static vec copysign(vec a, vec b) {
        const vec sign = _mm512_set1_ps(-0.0f);
        return _mm512_or_ps(_mm512_andnot_ps(sign, a), _mm512_and_ps(sign, b));
    }
    // max returns its second operand when either is NaN, so x second keeps NaN (as PyTorch).
    static vec relu(vec x) { return _mm512_max_ps(_mm512_setzero_ps(), x); }
    static vec exp(vec x) { return vexp::fast_exp(x); }
};

} // namespace

const Table& table_avx512() {
    static const Table t{Activations<Avx512>::run, Activations<Avx512>::swiglu};
    return t;
}

} // namespace dd::cpu::act
