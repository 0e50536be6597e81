// Array wrappers of the AVX2 exp approximations; the tail goes through a small buffer.
#include <cstring>

#include "vexp.h"
#include "vexp_avx2.h"

namespace dd::cpu::vexp {

template <class F>
static void apply(F f, const float* x, float* y, int64_t n) {
    int64_t i = 0;
    for (; i + 8 <= n; i += 8) _mm256_storeu_ps(y + i, f(_mm256_loadu_ps(x + i)));
    if (i < n) {
        float buf[8] = {};
        std::memcpy(buf, x + i, size_t(n - i) * sizeof(float));
        _mm256_storeu_ps(buf, f(_mm256_loadu_ps(buf)));
        std::memcpy(y + i, buf, size_t(n - i) * sizeof(float));
    }
}

void exp_avx2(const float* x, float* y, int64_t n) {
    apply([](__m256 v) { return fast_exp(v); }, x, y, n);
}
void exp2_avx2(const float* x, float* y, int64_t n) {
    apply([](__m256 v) { return fast_exp2(v); }, x, y, n);
}

} // namespace dd::cpu::vexp
