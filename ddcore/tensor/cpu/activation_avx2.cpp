// AVX2 activations: the shared loops (activation_simd.h) on 8-float vectors.
#include "activation_impl.h"
#include "activation_simd.h"
#include "vexp_avx2.h"

namespace dd::cpu::act {
namespace {

struct Avx2 {
    using vec = __m256;
    static constexpr int W = 8;
    static vec loadu(const float* p) { return _mm256_loadu_ps(p); }
    static void storeu(float* p, vec x) { _mm256_storeu_ps(p, x); }
    static vec set1(float v) { return _mm256_set1_ps(v); }
    static vec add(vec a, vec b) { return _mm256_add_ps(a, b); }
    static vec sub(vec a, vec b) { return _mm256_sub_ps(a, b); }
    static vec mul(vec a, vec b) { return _mm256_mul_ps(a, b); }
    static vec div(vec a, vec b) { return _mm256_div_ps(a, b); }
    static vec fma(vec a, vec b, vec c) { return _mm256_fmadd_ps(a, b, c); }
    static vec abs(vec a) { return _mm256_andnot_ps(_mm256_set1_ps(-0.0f), a); }
    static vec copysign(vec a, vec b) {
        const vec sign = _mm256_set1_ps(-0.0f);
        return _mm256_or_ps(_mm256_andnot_ps(sign, a), _mm256_and_ps(sign, b));
    }
    // max returns its second operand when either is NaN, so x second keeps NaN (as PyTorch).
    static vec relu(vec x) { return _mm256_max_ps(_mm256_setzero_ps(), x); }
    static vec exp(vec x) { return vexp::fast_exp(x); }
};

} // namespace

const Table& table_avx2() {
    static const Table t{Activations<Avx2>::run, Activations<Avx2>::swiglu};
    return t;
}

} // namespace dd::cpu::act
