// matmul: y = x * W^T + bias, W in any weight type. Large products go through the blocked
// GEMM driver with W's rows packed (and converted to f32) panel by panel; products with only a
// few rows of x skip packing and take dot products against each converted row of W.
#include <omp.h>

#include <algorithm>
#include <cstdint>

#include "../error.h"
#include "../quant.h"
#include "gemm.h"
#include "dequant_k.h"
#include "kernels.h"
#include "qgemm.h"

namespace dd::cpu {
namespace {

// Below this many rows, packing W would cost more than the multiply itself.
constexpr int64_t kFewRows = 8;

// Rows [first, first + n) of W as the B operand of one panel.
class WeightPanel : public gemm::PackedPanelB {
public:
    WeightPanel(const gemm::RowSource& w, int64_t first, int64_t n, const gemm::Kernel& kern,
                float* buffer, float* scratch)
        : PackedPanelB(n, kern.nr, kern.kc, buffer, scratch), w_(w), first_(first), ops_(kern.operands) {}

protected:
    void pack_strip(int64_t j0, int64_t k0, int64_t kc, float* dst, float* scratch) const override {
        gemm::pack_panel(w_, first_ + j0, int(std::min<int64_t>(nr_, n_ - j0)), nr_, k0, kc, dst, scratch, ops_);
    }

private:
    gemm::RowSource w_;
    int64_t first_;
    gemm::Operands ops_;
};

// Panel column j is column j of y (the panel's base pointer already points at its first one).
class SameColumns : public gemm::ColumnMap {
public:
    int64_t offset(int64_t j) const override { return j; }
    int64_t run(int64_t j) const override { return INT64_MAX - j; }
};

void check_args(int64_t M, int64_t N, int64_t K, const float* x, int64_t ldx, const void* w,
                DType wtype, float* y, int64_t ldy) {
    if (M < 0 || N < 0 || K < 0)
        fail("matmul: sizes must be >= 0 (got M %lld, N %lld, K %lld)", (long long)M,
             (long long)N, (long long)K);
    if (M > 0 && N > 0 && (!y || (K > 0 && (!x || !w)))) fail("matmul: x, w and y must be non-null");
    gemm::check_weight_type("matmul", wtype, K, M > 0 && N > 0 ? w : nullptr);
    if (M == 0 || N == 0) return;
    if (ldx < K) fail("matmul: ldx %lld is smaller than K %lld", (long long)ldx, (long long)K);
    if (ldy < N) fail("matmul: ldy %lld is smaller than N %lld", (long long)ldy, (long long)N);
    if (K > 0) {
        const float* x_end = x + (M - 1) * ldx + K;
        const float* y_end = y + (M - 1) * ldy + N;
        if (x < y_end && y < x_end) fail("matmul: x and y overlap; y must be a separate buffer");
    }
}

void fill_bias(int64_t M, int64_t N, const float* bias, float* y, int64_t ldy) {
    for (int64_t m = 0; m < M; ++m)
        for (int64_t n = 0; n < N; ++n) y[m * ldy + n] = bias ? bias[n] : 0.0f;
}

// The epilogue over whole rows, for the paths that do not go through gemm_panel.
void apply_rows(const Epilogue* epi, int64_t M, int64_t N, float* y, int64_t ldy) {
    if (!epi) return;
#pragma omp parallel for schedule(static) if (M * N > (int64_t(1) << 16))
    for (int64_t m = 0; m < M; ++m) epi->apply(y + m * ldy, N);
}

void few_rows(const gemm::Kernel& kern, int64_t M, int64_t N, int64_t K, const float* x,
              int64_t ldx, const gemm::RowSource& w, const float* bias, float* y, int64_t ldy) {
    const int nth = int(std::max<int64_t>(1, std::min<int64_t>(threads(), N)));
    float* const rows = w.type != DType::F32 ? gemm::thread_buffer(gemm::Slot::Rows, size_t(nth) * size_t(K)) : nullptr;
    const auto* wbase = static_cast<const unsigned char*>(w.data);
#pragma omp parallel for schedule(static) num_threads(nth) if (nth > 1)
    for (int64_t n = 0; n < N; ++n) {
        const unsigned char* src = wbase + size_t(n) * w.row_bytes;
        const float* wr = reinterpret_cast<const float*>(src);
        if (w.type != DType::F32) {
            float* buf = rows + size_t(omp_get_thread_num()) * size_t(K);
            dequantize_row_simd(w.type, src, buf, K);
            wr = buf;
        }
        for (int64_t m = 0; m < M; ++m)
            y[m * ldy + n] = (bias ? bias[n] : 0.0f) + kern.dot(x + m * ldx, wr, K);
    }
}

} // namespace

void matmul(int64_t M, int64_t N, int64_t K, const float* x, int64_t ldx, const void* w,
            DType wtype, const float* bias, float* y, int64_t ldy, const Epilogue* epi) {
    check_args(M, N, K, x, ldx, w, wtype, y, ldy);
    if (M == 0 || N == 0) return;
    if (K == 0) {
        fill_bias(M, N, bias, y, ldy);
        return apply_rows(epi, M, N, y, ldy);
    }

    const gemm::Kernel kern = gemm::active_kernel(K, wtype, gemm::Product::Matmul);
    const gemm::RowSource wsrc{w, dtype_row_bytes(wtype, K), wtype};
    if (int8_matmul_used(wtype, M)) {
        qgemm::matmul(M, N, K, x, ldx, w, wtype, bias, y, ldy);
        return apply_rows(epi, M, N, y, ldy);
    }
    // bf16 operands go through the GEMM at any M, so the precision does not depend on M.
    if (M < kFewRows && kern.operands == gemm::Operands::F32) {
        few_rows(kern, M, N, K, x, ldx, wsrc, bias, y, ldy);
        return apply_rows(epi, M, N, y, ldy);
    }

    const int nth = std::max(1, threads());
    const int64_t nc = std::min(gemm::round_up(N, kern.nr), kern.nc);
    const gemm::Workspace ws = gemm::workspace(kern, nth);
    float* const panel = gemm::thread_buffer(gemm::Slot::PanelB, size_t(kern.kc) * size_t(nc));
    float* const scratch = wtype != DType::F32
        ? gemm::thread_buffer(gemm::Slot::PanelScratch, size_t(nth) * size_t(kern.nr) * size_t(kern.kc))
        : nullptr;

    const gemm::ASource xs{{x, size_t(ldx) * sizeof(float), DType::F32}, nullptr};
    const SameColumns cols;
    for (int64_t j0 = 0; j0 < N; j0 += nc) {
        const int64_t n = std::min(nc, N - j0);
        WeightPanel b(wsrc, j0, n, kern, panel, scratch);
        const gemm::PanelOutput out{y + j0, ldy, &cols, nullptr, bias ? bias + j0 : nullptr, epi};
        gemm::gemm_panel(kern, nth, xs, M, K, b, n, out, ws);
    }
}

} // namespace dd::cpu
