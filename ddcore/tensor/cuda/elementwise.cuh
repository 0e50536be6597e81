// The elementwise functions the CUDA kernels share: the unary ops (and affine), the binary
// ops, with the same float arithmetic wherever they run (a node on its own or in a GEMM's
// epilogue gives the same bits).
#pragma once
#include <cmath>

#include "../tensor.h"

namespace dd::cuda {

constexpr int kAffine = 100;  // unary code for x·scale + bias, beside the UnaryOp values

__device__ __forceinline__ float sigmoid(float v) { return 1.0f / (1.0f + expf(-v)); }

__device__ __forceinline__ float apply_unary(int op, float v, float s, float b) {
    switch (op) {
    case int(UnaryOp::Gelu): return 0.5f * v * (1.0f + erff(v * 0.70710678118654752f));
    case int(UnaryOp::Relu): return v <= 0.0f ? 0.0f : v;  // NaN stays NaN, as in PyTorch
    case int(UnaryOp::Silu): return v * sigmoid(v);
    case int(UnaryOp::Exp): return expf(v);
    case int(UnaryOp::ExpP1): return expf(v) + 1.0f;
    case int(UnaryOp::Sigmoid): return sigmoid(v);
    case kAffine: return __fadd_rn(__fmul_rn(v, s), b);
    default: return v;
    }
}

__device__ __forceinline__ float apply_binary(int op, float u, float v) {
    switch (op) {
    case int(BinaryOp::Add): return u + v;
    case int(BinaryOp::Sub): return u - v;
    case int(BinaryOp::Mul): return u * v;
    default: return u / v;
    }
}

} // namespace dd::cuda
