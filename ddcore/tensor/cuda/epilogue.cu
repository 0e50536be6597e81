// What follows a GEMM on its F32 output, in one pass: the bias, then the chain of elementwise
// nodes fused into it (../fusion.h: activations, residual adds, LayerScale multiplies).
// Unfused, each was a pass of its own over the whole output, reading and writing it again.
// The output is seen as rows of row_len values (a linear layer: one token's features; a
// convolution: one channel plane of one image), so neither the bias nor a partner row needs a
// division per element.
#include <algorithm>

#include "../fusion.h"
#include "elementwise.cuh"
#include "ops.cuh"

namespace dd::cuda {
namespace {

struct Step {
    int kind;  // a UnaryOp, or kAdd / kMul with `other`
    const float* other;
    uint32_t period;  // 0: other has the output's shape; else a row of `period` values repeated
};
constexpr int kAdd = -1, kMul = -2;

struct Chain {
    Step step[kMaxFusedSteps];
    int count;
};

// bias: per row (bias[r % bias_rows]) when bias_rows > 0, else per column (bias[j]).
template <class I>
__global__ void k_epilogue(float* y, I rows, I row_len, const float* bias, I bias_rows, Chain ch) {
    const bool bias_per_row = bias_rows > 0;
    for (I r = blockIdx.y; r < rows; r += gridDim.y) {
        const float rb = bias && bias_per_row ? bias[r % bias_rows] : 0.0f;
        for (I j = blockIdx.x * I(blockDim.x) + threadIdx.x; j < row_len; j += I(gridDim.x) * blockDim.x) {
            const I i = r * row_len + j;
            float v = y[i];
            // __fadd_rn / __fmul_rn: never contracted into an FMA with the next step, so the
            // bits are those of the separate kernels.
            if (bias) v = __fadd_rn(v, bias_per_row ? rb : bias[j]);
            // Unrolled, so every step is read at a constant index: indexing the parameter by a
            // run-time s copied the chain into a 104-byte local-memory frame per thread.
#pragma unroll
            for (int s = 0; s < kMaxFusedSteps; ++s) {
                if (s >= ch.count) break;
                const Step& st = ch.step[s];
                if (st.kind >= 0) {
                    v = apply_unary(st.kind, v, 0.0f, 0.0f);
                    continue;
                }
                const I k = st.period == 0 ? i : st.period == uint32_t(row_len) ? j : i % I(st.period);
                v = st.kind == kAdd ? __fadd_rn(v, st.other[k]) : __fmul_rn(v, st.other[k]);
            }
            y[i] = v;
        }
    }
}

} // namespace

void run_epilogue(Ctx& c, const Tensor* t, const std::vector<Tensor*>* chain, const float* bias, int64_t bias_rows,
                  int64_t row_len) {
    if (!bias && (!chain || chain->empty())) return;
    Chain ch{};
    if (chain) {
        const std::vector<FusedStep> steps = fused_steps(t, *chain);
        if (steps.size() > size_t(kMaxFusedSteps))
            fail_as(ErrorKind::Internal, "internal error: '%s' has more than %d fused nodes", t->name.c_str(),
                    kMaxFusedSteps);
        for (const FusedStep& f : steps) {
            Step& s = ch.step[ch.count++];
            s.kind = f.kind == FusedStep::Unary ? int(f.op) : f.kind == FusedStep::Add ? kAdd : kMul;
            s.other = f.other ? c.f32(f.other) : nullptr;
            s.period = uint32_t(f.period);
        }
    }
    float* y = c.f32(t);
    const int64_t n = t->nelements(), rows = n / row_len;
    const dim3 grid(unsigned(std::min<int64_t>((row_len + 255) / 256, 1024)), unsigned(std::min<int64_t>(rows, 65535)));
    if (fits_u32(n))
        k_epilogue<uint32_t><<<grid, 256, 0, c.stream>>>(y, uint32_t(rows), uint32_t(row_len), bias,
                                                         uint32_t(bias_rows), ch);
    else
        k_epilogue<uint64_t><<<grid, 256, 0, c.stream>>>(y, uint64_t(rows), uint64_t(row_len), bias,
                                                         uint64_t(bias_rows), ch);
    DD_CUDA_LAUNCHED();
}

bool cuda_fusable(const Tensor* t) { return t->op == Op::Linear || t->op == Op::Conv2d; }

} // namespace dd::cuda
