// Epilogue::apply: the fused elementwise steps on one run of outputs (see kernels.h).
#include <algorithm>

#include "kernels.h"

namespace dd::cpu {

void Epilogue::apply(float* c, int64_t n) const {
    const int64_t first = c - origin;
    for (int s = 0; s < count; ++s) {
        const EpilogueStep& st = steps[s];
        if (st.kind == EpilogueStep::Act) {
            activation(st.act, c, c, n);
            continue;
        }
        // Pieces of the run that read other contiguously (a period vector wraps around).
        for (int64_t i = 0; i < n;) {
            const int64_t at = st.period ? (first + i) % st.period : first + i;
            const int64_t len = st.period ? std::min(n - i, st.period - at) : n - i;
            const float* o = st.other + at;
            float* d = c + i;
            if (st.kind == EpilogueStep::Add) {
                for (int64_t j = 0; j < len; ++j) d[j] += o[j];
            } else {
                for (int64_t j = 0; j < len; ++j) d[j] *= o[j];
            }
            i += len;
        }
    }
}

} // namespace dd::cpu
