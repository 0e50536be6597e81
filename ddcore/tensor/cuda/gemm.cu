// cuBLAS GEMM wrapper and the Linear node: y = x·Wᵀ + b over rows of x, W of any DType.
// Column-major view: Y (N x M, ld N) = Wᵀ(K x N)ᵀ · X (K x M, ld ldx).
#include "ops.cuh"

namespace dd::cuda {

static cudaDataType_t cuda_type(GemmType g) {
    switch (g) {
    case GemmType::BF16: return CUDA_R_16BF;
    case GemmType::F16: return CUDA_R_16F;
    default: return CUDA_R_32F;
    }
}

void gemm(Ctx& c, GemmType g, bool trans_a, bool trans_b, int m, int n, int k, const void* A, int lda,
          long long stride_a, const void* B, int ldb, long long stride_b, float* C, int ldc, long long stride_c,
          int batch) {
    const float one = 1.0f, zero = 0.0f;
    const cudaDataType_t t = cuda_type(g);
    const cublasOperation_t ta = trans_a ? CUBLAS_OP_T : CUBLAS_OP_N, tb = trans_b ? CUBLAS_OP_T : CUBLAS_OP_N;
    // F32 operands with COMPUTE_32F under the default math mode: true FP32, no TF32.
    if (batch == 1)
        DD_CUBLAS_CHECK(cublasGemmEx(c.blas, ta, tb, m, n, k, &one, A, t, lda, B, t, ldb, &zero, C, CUDA_R_32F, ldc,
                                     CUBLAS_COMPUTE_32F, CUBLAS_GEMM_DEFAULT));
    else
        DD_CUBLAS_CHECK(cublasGemmStridedBatchedEx(c.blas, ta, tb, m, n, k, &one, A, t, lda, stride_a, B, t, ldb,
                                                   stride_b, &zero, C, CUDA_R_32F, ldc, stride_c, batch,
                                                   CUBLAS_COMPUTE_32F, CUBLAS_GEMM_DEFAULT));
}

void run_linear(Ctx& c, const Tensor* t) {
    const Tensor* x = t->src[0];
    const Tensor* w = t->src[1];
    const Tensor* b = t->src[2];
    const int64_t M = x->nrows(), K = x->ne[0], N = w->ne[1];
    const GemmType g = gemm_type(c.precision);
    float* y = c.f32(t);

    std::unique_ptr<Scratch> wkeep;
    const void* W = weight_operand(c, w, N, K, g, wkeep);

    // ops.cpp guarantees packed rows at one stride; a degenerate stride (fewer than K floats,
    // e.g. a broadcast row) is packed first, as are 16-bit operands.
    int64_t ldx = M > 1 ? int64_t(x->nb[1] / sizeof(float)) : K;
    const void* X = c.ptr(x);
    std::unique_ptr<Scratch> xkeep;
    if (g != GemmType::F32 || ldx < K) {
        xkeep = std::make_unique<Scratch>(c.stream, size_t(M * K) * gemm_type_bytes(g));
        convert_rows(c.stream, c.f32(x), ldx, M, K, g, xkeep->as<void>());
        X = xkeep->as<void>();
        ldx = K;
    }
    gemm(c, g, true, false, int(N), int(M), int(K), W, int(K), 0, X, int(ldx), 0, y, int(N), 0, 1);
    if (b) add_bias(c.stream, y, c.f32(b), M, N, 1);
}

} // namespace dd::cuda
