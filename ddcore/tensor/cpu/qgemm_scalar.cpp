// Reference int8 micro-kernel: the semantics of qgemm.h written out plainly. Tests hold the
// SIMD kernels to it; it is not meant to be fast.
#include "qgemm.h"

namespace dd::cpu::qgemm {
namespace {

constexpr int kWidth = 8, kMr = 4, kGr = 1;

void tile(const Tile& t, int sub, bool signed_q) {
    const int64_t sb = sub_bytes(sub, kWidth);
    for (int i = 0; i < t.rows; ++i) {
        const int8_t* qa = t.a.q + i * t.a.ldq;
        const float* sa = t.a.s + i * t.a.lds;
        for (int j = 0; j < t.cols; ++j) {
            const uint8_t* g = t.w + (j / kWidth) * t.group_bytes;
            const int c = j % kWidth;
            float acc = 0;
            for (int64_t s = 0; s < t.nsub; ++s, g += sb) {
                int32_t dot = 0;
                for (int k = 0; k < sub; ++k) {
                    const uint8_t code = g[((k / 4) * kWidth + c) * 4 + k % 4];
                    const int wq = signed_q ? int(int8_t(code)) : int(code);
                    dot += wq * int(qa[s * sub + k]);
                }
                const float* dw = reinterpret_cast<const float*>(g + sub * kWidth);
                acc += (sa[2 * s] * dw[c]) * float(dot) + sa[2 * s + 1] * dw[kWidth + c];
            }
            t.y[i * t.ldy + j] = (t.bias ? t.bias[j] : 0.0f) + acc;
        }
    }
}

} // namespace

Kernel kernel_scalar() { return Kernel{kWidth, kMr, kGr, tile, "scalar"}; }

} // namespace dd::cpu::qgemm
