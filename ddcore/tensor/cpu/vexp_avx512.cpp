// Array wrappers of the AVX-512 exp approximations; the tail uses masked loads/stores.
#include "vexp.h"
#include "vexp_avx512.h"

namespace dd::cpu::vexp {

template <class F>
static void apply(F f, const float* x, float* y, int64_t n) {
    int64_t i = 0;
    for (; i + 16 <= n; i += 16) _mm512_storeu_ps(y + i, f(_mm512_loadu_ps(x + i)));
    if (i < n) {
        const __mmask16 m = __mmask16((1u << (n - i)) - 1);
        _mm512_mask_storeu_ps(y + i, m, f(_mm512_maskz_loadu_ps(m, x + i)));
    }
}

void exp_avx512(const float* x, float* y, int64_t n) {
    apply([](__m512 v) { return fast_exp(v); }, x, y, n);
}
void exp2_avx512(const float* x, float* y, int64_t n) {
    apply([](__m512 v) { return fast_exp2(v); }, x, y, n);
}

} // namespace dd::cpu::vexp
