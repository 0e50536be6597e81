// Node runners of the CUDA backend, one family per .cu file. Each reads t->src[...] and writes
// t (contiguous F32) on ctx.stream; nothing here synchronises with the host.
#pragma once
#include <memory>
#include <vector>

#include "common.cuh"

namespace dd::cuda {

// ---- host-built tables, uploaded once before the graph runs --------------------------------
// Appends what node t needs on the device (group table, RoPE positions and frequencies,
// resampling taps) to blob, 16-byte aligned; returns its offset. Nodes without tables: none.
size_t prepare_attention(const Tensor* t, std::vector<unsigned char>& blob);
size_t prepare_rope(const Tensor* t, std::vector<unsigned char>& blob);
size_t prepare_resize(const Tensor* t, std::vector<unsigned char>& blob);
size_t blob_append(std::vector<unsigned char>& blob, const void* data, size_t bytes);

// ---- runners -------------------------------------------------------------------------------
void run_cont(Ctx& c, const Tensor* t);
void run_concat(Ctx& c, const Tensor* t);
// chain: the nodes fused into t (null: none), applied in its epilogue.
void run_linear(Ctx& c, const Tensor* t, const std::vector<Tensor*>* chain = nullptr);
void run_conv2d(Ctx& c, const Tensor* t, const std::vector<Tensor*>* chain = nullptr);
void run_conv_transpose2d(Ctx& c, const Tensor* t);
void run_attention(Ctx& c, const Tensor* t);
void run_layer_norm(Ctx& c, const Tensor* t);
void run_rope2d(Ctx& c, const Tensor* t);
void run_unary(Ctx& c, const Tensor* t);  // also Affine
void run_binary(Ctx& c, const Tensor* t);
void run_swiglu(Ctx& c, const Tensor* t);
void run_resize(Ctx& c, const Tensor* t);

// Packed copy of a strided F32 tensor into dst (device), for Backend::read of views.
void copy_strided(cudaStream_t s, const DevT& src, float* dst);

// ---- GEMM building blocks (gemm.cu, convert.cu) --------------------------------------------
// Element type of GEMM operands: F32 (SGEMM, no TF32), BF16 or F16 (tensor cores, F32 sums).
enum class GemmType { F32, BF16, F16 };
GemmType gemm_type(Precision p);
size_t gemm_type_bytes(GemmType g);

// C (column-major m x n, ldc, F32) = op(A) op(B) for `batch` matrices at the given strides
// (elements); A and B are of type g.
void gemm(Ctx& c, GemmType g, bool trans_a, bool trans_b, int m, int n, int k, const void* A, int lda,
          long long stride_a, const void* B, int ldb, long long stride_b, float* C, int ldc, long long stride_c,
          int batch);

// Y (m x n column-major, ld m, F32) = Aᵀ B + bias (per row of Y) through cuBLASLt, A (k x m)
// and B (k x n) packed columns of type g (BF16 or F16). False: no algorithm, nothing launched.
bool gemm_bias_lt(Ctx& c, GemmType g, int m, int n, int k, const void* A, const void* B, float* Y, const float* bias);

// Weight w (rows x k elements of any DType) as GEMM operand type g: the device copy itself
// when the types agree; else, for a model weight, its converted copy, made on first use and
// kept in the backend's cache (c.converted); for a tensor the graph computes, a converted copy
// in `keep`.
const void* weight_operand(Ctx& c, const Tensor* w, int64_t rows, int64_t k, GemmType g,
                           std::unique_ptr<Scratch>& keep);
// rows x k floats at row stride ld (elements) -> packed rows x k of type g in dst.
void convert_rows(cudaStream_t s, const float* x, int64_t ld, int64_t rows, int64_t k, GemmType g, void* dst);
// ---- GEMM epilogues (epilogue.cu) ---------------------------------------------------------
// In one pass over GEMM node t's F32 output, seen as rows of row_len values: + bias (null: none;
// with bias_rows > 0 per row r, bias[r % bias_rows], else per column j, bias[j]), then the
// nodes of `chain` (null or empty: none), fused into t by find_fusions with cuda_fusable.
void run_epilogue(Ctx& c, const Tensor* t, const std::vector<Tensor*>* chain, const float* bias, int64_t bias_rows,
                  int64_t row_len);
bool cuda_fusable(const Tensor* t);  // Linear and Conv2d, any weight type

} // namespace dd::cuda
