// Layout ops: strided -> contiguous copies and concatenation.
#include <cstring>

#include "node_ops.h"

namespace dd::cpu {

void copy_strided_f32(const Tensor* s, float* dst) {
    const int64_t n0 = s->ne[0], rows = s->nrows();
    const bool packed_rows = s->rows_contiguous();
#pragma omp parallel for schedule(static)
    for (int64_t r = 0; r < rows; ++r) {
        const int64_t i1 = r % s->ne[1], i2 = (r / s->ne[1]) % s->ne[2], i3 = r / (s->ne[1] * s->ne[2]);
        float* d = dst + r * n0;
        const float* row = at(s, 0, i1, i2, i3);
        if (packed_rows) {
            std::memcpy(d, row, size_t(n0) * sizeof(float));
        } else {
            const size_t step = s->nb[0] / sizeof(float);
            for (int64_t i = 0; i < n0; ++i) d[i] = row[i * step];
        }
    }
}

void run_cont(Tensor* t) { copy_strided_f32(t->src[0], t->f32()); }

void run_concat(Tensor* t) {
    const Tensor* a = t->src[0];
    const Tensor* b = t->src[1];
    const int dim = t->ip[0];
    const int64_t rows = t->nrows();
#pragma omp parallel for schedule(static)
    for (int64_t r = 0; r < rows; ++r) {
        int64_t idx[4] = {0, r % t->ne[1], (r / t->ne[1]) % t->ne[2], r / (t->ne[1] * t->ne[2])};
        float* d = t->f32() + r * t->ne[0];
        if (dim == 0) {
            for (int64_t i = 0; i < a->ne[0]; ++i) d[i] = *at(a, i, idx[1], idx[2], idx[3]);
            for (int64_t i = 0; i < b->ne[0]; ++i) d[a->ne[0] + i] = *at(b, i, idx[1], idx[2], idx[3]);
            continue;
        }
        const Tensor* s = idx[dim] < a->ne[dim] ? a : b;
        if (s == b) idx[dim] -= a->ne[dim];
        for (int64_t i = 0; i < t->ne[0]; ++i) d[i] = *at(s, i, idx[1], idx[2], idx[3]);
    }
}

} // namespace dd::cpu
