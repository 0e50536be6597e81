// Graph-node runners of the CPU backend: each reads t->src[...] and writes t (contiguous F32).
// Heavy ops hand over to the raw kernels of kernels.h; the rest are strided loops here.
#pragma once
#include <cstdint>

#include "../tensor.h"
#include "kernels.h"

namespace dd::cpu {

// Address of element (i0, i1, i2, i3) of a strided tensor.
inline float* at(const Tensor* t, int64_t i0, int64_t i1, int64_t i2, int64_t i3) {
    return reinterpret_cast<float*>(static_cast<unsigned char*>(t->data) + i0 * t->nb[0] + i1 * t->nb[1] +
                                    i2 * t->nb[2] + i3 * t->nb[3]);
}

void copy_strided_f32(const Tensor* src, float* dst);

void run_cont(Tensor* t);
void run_concat(Tensor* t);
void run_linear(Tensor* t, const Epilogue* epi = nullptr);
void run_conv2d(Tensor* t, const Epilogue* epi = nullptr);
void run_conv_transpose2d(Tensor* t);
void run_attention(Tensor* t);
void run_layer_norm(Tensor* t);
void run_rope2d(Tensor* t);
void run_unary(Tensor* t);
void run_binary(Tensor* t);
void run_affine(Tensor* t);
void run_swiglu(Tensor* t);
void run_resize(Tensor* t);

} // namespace dd::cpu
