// Scalar attention: the reference path. One query row at a time, all its scores in a buffer
// (O(keys) per thread, never lq x lk), exact two-pass softmax, double accumulation.
#include <algorithm>
#include <cmath>

#include "attention_impl.h"

namespace dd::cpu::attn {

static size_t scalar_scratch(int64_t dim, int64_t keys) {
    return size_t(keys + dim) * sizeof(double);
}

static void scalar_run(const Tile& t, void* scratch) {
    const int64_t nk = t.kv.n_blocks * t.kv.lk, d = t.dim;
    double* s = static_cast<double*>(scratch);
    double* acc = s + nk;
    for (int64_t i = 0; i < t.rows; ++i) {
        const float* q = t.q + i * t.q_tok;
        double mx = -INFINITY;
        for (int64_t j = 0; j < nk; ++j) {
            const float* k = t.kv.k[j / t.kv.lk] + (j % t.kv.lk) * t.kv.k_tok;
            double dot = 0;
            for (int64_t c = 0; c < d; ++c) dot += double(q[c]) * k[c];
            s[j] = dot * t.scale;
            mx = std::max(mx, s[j]);
        }
        std::fill(acc, acc + d, 0.0);
        double sum = 0;
        for (int64_t j = 0; j < nk; ++j) {
            const double p = std::exp(s[j] - mx);
            const float* v = t.kv.v[j / t.kv.lk] + (j % t.kv.lk) * t.kv.v_tok;
            sum += p;
            for (int64_t c = 0; c < d; ++c) acc[c] += p * v[c];
        }
        float* o = t.out + i * t.o_tok;
        for (int64_t c = 0; c < d; ++c) o[c] = float(acc[c] / sum);
    }
}

Kernel kernel_scalar() { return Kernel{16, false, scalar_scratch, scalar_run}; }

} // namespace dd::cpu::attn
