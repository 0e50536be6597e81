// Array wrappers of the NEON exp approximations; the tail goes through a small buffer.
#include <cstring>

#include "vexp.h"
#include "vexp_neon.h"

namespace dd::cpu::vexp {

template <class F>
static void apply(F f, const float* x, float* y, int64_t n) {
    int64_t i = 0;
    for (; i + 4 <= n; i += 4) vst1q_f32(y + i, f(vld1q_f32(x + i)));
    if (i < n) {
        float buf[4] = {};
        std::memcpy(buf, x + i, size_t(n - i) * sizeof(float));
        vst1q_f32(buf, f(vld1q_f32(buf)));
        std::memcpy(y + i, buf, size_t(n - i) * sizeof(float));
    }
}

void exp_neon(const float* x, float* y, int64_t n) {
    apply([](float32x4_t v) { return fast_exp(v); }, x, y, n);
}
void exp2_neon(const float* x, float* y, int64_t n) {
    apply([](float32x4_t v) { return fast_exp2(v); }, x, y, n);
}

} // namespace dd::cpu::vexp
