// cuBLAS GEMM wrappers and the Linear node: y = x·Wᵀ + b over rows of x, W of any DType.
// Column-major view: Y (N x M, ld N) = Wᵀ(K x N)ᵀ · X (K x M, ld ldx).
#include <algorithm>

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

LtPlans::LtPlans(void* ws, size_t ws_bytes) : workspace(ws), workspace_bytes(ws_bytes) {
    DD_CUBLAS_CHECK(cublasLtCreate(&handle));
}

LtPlans::~LtPlans() {
    for (auto& [key, p] : plans_) {
        cublasLtMatrixLayoutDestroy(p.a);
        cublasLtMatrixLayoutDestroy(p.b);
        cublasLtMatrixLayoutDestroy(p.d);
        cublasLtMatmulDescDestroy(p.op);
    }
    if (handle) cublasLtDestroy(handle);
}

LtPlan& LtPlans::plan(cudaDataType_t operand, int m, int n, int k, uint32_t align) {
    const Key key{int(operand), m, n, k, align};
    auto it = plans_.find(key);
    if (it != plans_.end()) return it->second;
    LtPlan p;
    DD_CUBLAS_CHECK(cublasLtMatmulDescCreate(&p.op, CUBLAS_COMPUTE_32F, CUDA_R_32F));
    const cublasOperation_t ta = CUBLAS_OP_T, tb = CUBLAS_OP_N;
    DD_CUBLAS_CHECK(cublasLtMatmulDescSetAttribute(p.op, CUBLASLT_MATMUL_DESC_TRANSA, &ta, sizeof ta));
    DD_CUBLAS_CHECK(cublasLtMatmulDescSetAttribute(p.op, CUBLASLT_MATMUL_DESC_TRANSB, &tb, sizeof tb));
    const cublasLtEpilogue_t epi = CUBLASLT_EPILOGUE_BIAS;
    DD_CUBLAS_CHECK(cublasLtMatmulDescSetAttribute(p.op, CUBLASLT_MATMUL_DESC_EPILOGUE, &epi, sizeof epi));
    const cudaDataType_t bias_type = CUDA_R_32F;
    DD_CUBLAS_CHECK(cublasLtMatmulDescSetAttribute(p.op, CUBLASLT_MATMUL_DESC_BIAS_DATA_TYPE, &bias_type, sizeof bias_type));
    DD_CUBLAS_CHECK(cublasLtMatrixLayoutCreate(&p.a, operand, k, m, k));
    DD_CUBLAS_CHECK(cublasLtMatrixLayoutCreate(&p.b, operand, k, n, k));
    DD_CUBLAS_CHECK(cublasLtMatrixLayoutCreate(&p.d, CUDA_R_32F, m, n, m));
    cublasLtMatmulPreference_t pref;
    DD_CUBLAS_CHECK(cublasLtMatmulPreferenceCreate(&pref));
    DD_CUBLAS_CHECK(cublasLtMatmulPreferenceSetAttribute(pref, CUBLASLT_MATMUL_PREF_MAX_WORKSPACE_BYTES, &workspace_bytes,
                                                         sizeof workspace_bytes));
    for (cublasLtMatmulPreferenceAttributes_t attr :
         {CUBLASLT_MATMUL_PREF_MIN_ALIGNMENT_A_BYTES, CUBLASLT_MATMUL_PREF_MIN_ALIGNMENT_B_BYTES,
          CUBLASLT_MATMUL_PREF_MIN_ALIGNMENT_C_BYTES, CUBLASLT_MATMUL_PREF_MIN_ALIGNMENT_D_BYTES})
        DD_CUBLAS_CHECK(cublasLtMatmulPreferenceSetAttribute(pref, attr, &align, sizeof align));
    cublasLtMatmulHeuristicResult_t result{};
    int found = 0;
    const cublasStatus_t st = cublasLtMatmulAlgoGetHeuristic(handle, p.op, p.a, p.b, p.d, p.d, pref, 1, &result, &found);
    cublasLtMatmulPreferenceDestroy(pref);
    p.usable = st == CUBLAS_STATUS_SUCCESS && found > 0;
    p.algo = result.algo;
    return plans_.emplace(key, p).first->second;
}

// Y (m x n, ld m, F32) = Aᵀ B + bias[row] with A (k x m) and B (k x n) packed 16-bit columns:
// the linear layer's y = x·Wᵀ + b in column-major terms (m = out features, n = rows of x).
// Descriptors and the heuristic's algorithm are kept per shape; false (nothing launched) when
// cuBLASLt has no algorithm for it, and the caller takes the plain path.
static uint32_t alignment_of(const void* p) {
    uint32_t a = 256;
    while (a > 1 && uintptr_t(p) % a) a /= 2;
    return a;
}

bool gemm_bias_lt(Ctx& c, GemmType g, int m, int n, int k, const void* A, const void* B, float* Y, const float* bias) {
    // The bias epilogue reads the vector in 16-byte pieces (an unaligned one faults).
    if (uintptr_t(bias) % 16) return false;
    const uint32_t align = std::min({alignment_of(A), alignment_of(B), alignment_of(Y)});
    LtPlan& p = c.lt->plan(g == GemmType::BF16 ? CUDA_R_16BF : CUDA_R_16F, m, n, k, align);
    if (!p.usable) return false;
    DD_CUBLAS_CHECK(cublasLtMatmulDescSetAttribute(p.op, CUBLASLT_MATMUL_DESC_BIAS_POINTER, &bias, sizeof bias));
    const float one = 1.0f, zero = 0.0f;
    const cublasStatus_t st = cublasLtMatmul(c.lt->handle, p.op, &one, A, p.a, B, p.b, &zero, Y, p.d, Y, p.d, &p.algo,
                                             c.lt->workspace, c.lt->workspace_bytes, c.stream);
    if (st == CUBLAS_STATUS_NOT_SUPPORTED) {  // nothing was launched: the plain path, from now on
        p.usable = false;
        return false;
    }
    if (st != CUBLAS_STATUS_SUCCESS) cublas_fail(st, "cublasLtMatmul", __FILE__, __LINE__);
    return true;
}

void run_linear(Ctx& c, const Tensor* t, const std::vector<Tensor*>* chain) {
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
    // 16-bit operands: cuBLASLt adds the bias in the GEMM's epilogue (one pass over y saved).
    if (b && g != GemmType::F32 && c.lt && gemm_bias_lt(c, g, int(N), int(M), int(K), W, X, y, c.f32(b))) {
        run_epilogue(c, t, chain, nullptr, 0, N);
        return;
    }
    gemm(c, g, true, false, int(N), int(M), int(K), W, int(K), 0, X, int(ldx), 0, y, int(N), 0, 1);
    run_epilogue(c, t, chain, b ? c.f32(b) : nullptr, 0, N);
}

} // namespace dd::cuda
