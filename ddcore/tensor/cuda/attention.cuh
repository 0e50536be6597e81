// The attention node's arguments as the two CUDA kernels see them: the F32 CUDA-core kernel
// (attention.cu, any head size up to 128, the F32 precision) and the tensor-core kernel
// (attention_mma.cu, 16-bit operands, the bf16/f16 precisions).
#pragma once
#include <cstdint>

#include "common.cuh"

namespace dd::cuda {

struct AttnArgs {
    const char *q, *k, *v;
    int64_t q_nb[4], k_nb[4], v_nb[4];  // byte strides: [1] head, [2] token, [3] batch
    int D, H, Lq, Lk, ng;
    const int32_t* groups;  // kv batch of (query batch b, group g) at b * ng + g; null: b itself
    float scale;
    float* out;  // (D, H, Lq, B) packed
};

// Rows of key/value token t (0 <= t < Lk * ng, groups concatenated) for query batch b, head h:
// the grouped form reads its kv batch from the table, never gathering the rows.
__device__ __forceinline__ void kv_rows(const AttnArgs& a, int b, int h, int64_t t, const char** kr, const char** vr) {
    // t < Lk * ng fits 32 bits; the ungrouped form (uniform across the block) divides nothing.
    const uint32_t gi = a.ng == 1 ? 0u : uint32_t(t) / uint32_t(a.Lk);
    const int64_t tok = t - int64_t(gi) * a.Lk;
    const int64_t kb = a.groups ? a.groups[int64_t(b) * a.ng + gi] : b;
    *kr = a.k + kb * a.k_nb[3] + int64_t(h) * a.k_nb[1] + tok * a.k_nb[2];
    *vr = a.v + kb * a.v_nb[3] + int64_t(h) * a.v_nb[1] + tok * a.v_nb[2];
}

// Threads 0..tile-1 of the block resolve the key/value rows of tokens [t0, t0 + tile) into
// krow/vrow (null past the end); the caller synchronises before reading them.
__device__ __forceinline__ void stage_kv_rows(const AttnArgs& a, int b, int h, int64_t t0, int tile,
                                              const char** krow, const char** vrow) {
    const int tid = threadIdx.x;
    if (tid >= tile) return;
    const int64_t t = t0 + tid;
    const char *kr = nullptr, *vr = nullptr;
    if (t < int64_t(a.Lk) * a.ng) kv_rows(a, b, h, t, &kr, &vr);
    krow[tid] = kr;
    vrow[tid] = vr;
}

// Whether the tensor-core kernel takes these arguments (head size, 16-byte aligned rows).
bool flash_mma_supported(const AttnArgs& a);
// softmax(q kᵀ scale) v with q, k, v rounded to `operand` (BF16 or F16), F32 accumulation;
// kv_batch: the batches of k and v (those the group table indexes; batch when ungrouped).
void flash_mma(const AttnArgs& a, int kv_batch, int batch, Precision operand, cudaStream_t s);

} // namespace dd::cuda
