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

// Whether the tensor-core kernel takes these arguments (head size, 16-byte aligned rows).
bool flash_mma_supported(const AttnArgs& a);
// softmax(q kᵀ scale) v with q, k, v rounded to `operand` (BF16 or F16), F32 accumulation.
void flash_mma(const AttnArgs& a, int batch, Precision operand, cudaStream_t s);

} // namespace dd::cuda
