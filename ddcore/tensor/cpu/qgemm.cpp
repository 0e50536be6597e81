// Driver of the int8 GEMM (qgemm.h): quantizes the activation rows, re-arranges the weights
// (both per call, into per-thread scratch: they cost O((M + N) K) against the O(M N K) product,
// and need no persistent copy of the model), then runs register tiles over blocks of rows and
// chunks of columns with a dynamic OpenMP schedule, as the f32 driver does.
#include "qgemm.h"

#include <omp.h>

#include <algorithm>

#include "gemm.h"
#include "kernels.h"

namespace dd::cpu {

namespace {
WeightPath g_path = WeightPath::Auto;
}

void set_weight_path(WeightPath p) { g_path = p; }
WeightPath weight_path() { return g_path; }

namespace qgemm {
namespace {

constexpr int64_t kRowBlock = 64;     // rows per work item: their codes (64 x K bytes) stay in L2
constexpr int64_t kChunkCols = 256;   // columns per work item

} // namespace

Kernel active_kernel() {
    switch (active_isa()) {
#if defined(DD_ARCH_X86)
    case Isa::Avx512: return vnni_active() ? kernel_avx512_vnni() : kernel_avx512bw();
    case Isa::Avx2: return kernel_avx2();
#endif
#if defined(DD_ARCH_ARM64)
    case Isa::Neon: return kernel_neon();
#endif
    default: return kernel_scalar();
    }
}

// Where the int8 path was measured faster than dequantize-to-f32 (docs/quantization.md,
// Kernels): AVX2, every block type. The AVX-512 kernels (VNNI and BW) have been verified only
// with the intrinsics emulated, not yet on AVX-512 hardware, so AVX-512 CPUs keep the f32 path
// (itself measured at 80-85 % of peak) until a measurement there says otherwise; NEON and
// scalar likewise. set_weight_path(Int8) runs them (the tests do).
bool faster_than_f32(Isa isa, DType t) {
    Format f;
    if (!has_format(t, &f)) return false;
    return isa == Isa::Avx2;
}

} // namespace qgemm

const char* int8_kernel_name() { return qgemm::active_kernel().name; }

bool int8_matmul_used(DType t, int64_t M) {
    qgemm::Format f;
    if (!qgemm::has_format(t, &f)) return false;
    switch (g_path) {
    case WeightPath::Int8: return true;
    case WeightPath::Dequant: return false;
    default:  // below 8 rows the per-row dot products (matmul.cpp) do not pack at all
        return M >= 8 && qgemm::faster_than_f32(active_isa(), t);
    }
}

namespace qgemm {

void matmul(int64_t M, int64_t N, int64_t K, const float* x, int64_t ldx, const void* w, DType t,
            const float* bias, float* y, int64_t ldy) {
    Format f{};
    has_format(t, &f);
    const Kernel k = active_kernel();
    const int nth = std::max(1, threads());
    const int64_t nsub = K / f.sub;
    // Whole register tiles of groups: the columns past N are zero and never stored.
    const int64_t groups = gemm::round_up((N + k.width - 1) / k.width, k.gr);
    const int64_t gb = nsub * sub_bytes(f.sub, k.width);
    const size_t w_bytes = size_t(groups) * size_t(gb);
    const size_t aq_bytes = size_t(M) * size_t(K);
    auto* wp = reinterpret_cast<uint8_t*>(gemm::thread_buffer(gemm::Slot::QWeights, w_bytes / 4 + 16));
    auto* aq = reinterpret_cast<int8_t*>(gemm::thread_buffer(gemm::Slot::QActs, aq_bytes / 4 + 16));
    float* as = gemm::thread_buffer(gemm::Slot::QActScales, size_t(M) * size_t(2 * nsub));
    auto* ai = reinterpret_cast<int32_t*>(gemm::thread_buffer(gemm::Slot::QActSums, size_t(M) * size_t(nsub)));
    const size_t scratch_n = pack_scratch_floats(K, k.width);
    float* scratch = gemm::thread_buffer(gemm::Slot::PrepackScratch, size_t(nth) * scratch_n);

    const int64_t row_blocks = (M + kRowBlock - 1) / kRowBlock;
    const int64_t chunk_groups = std::max<int64_t>(k.gr, kChunkCols / k.width / k.gr * k.gr);
    const int64_t chunks = (groups + chunk_groups - 1) / chunk_groups;
    const Acts acts{aq, K, as, 2 * nsub, ai, nsub};

#pragma omp parallel num_threads(nth) if (nth > 1)
    {
        float* own = scratch + size_t(omp_get_thread_num()) * scratch_n;
#pragma omp for schedule(static)
        for (int64_t g = 0; g < groups; ++g)
            pack_weights(t, w, dtype_row_bytes(t, K), N, K, k.width, g, g + 1, wp + g * gb, own);
#pragma omp for schedule(static) nowait
        for (int64_t m = 0; m < M; ++m)
            quantize_row_q8(x + m * ldx, K, f.sub, aq + m * K, as + m * 2 * nsub, ai + m * nsub);
#pragma omp barrier
#pragma omp for schedule(dynamic, 1)
        for (int64_t item = 0; item < row_blocks * chunks; ++item) {
            const int64_t i0 = (item / chunks) * kRowBlock, i1 = std::min(M, i0 + kRowBlock);
            const int64_t c0 = (item % chunks) * chunk_groups, c1 = std::min(groups, c0 + chunk_groups);
            for (int64_t g = c0; g < c1; g += k.gr) {
                Tile tl;
                tl.w = wp + g * gb;
                tl.group_bytes = gb;
                tl.nsub = nsub;
                tl.bias = bias ? bias + g * k.width : nullptr;
                tl.groups = k.gr;
                tl.cols = int(std::min<int64_t>(int64_t(tl.groups) * k.width, N - g * k.width));
                for (int64_t i = i0; i < i1; i += k.mr) {
                    tl.rows = int(std::min<int64_t>(k.mr, i1 - i));
                    tl.a = Acts{acts.q + i * acts.ldq, acts.ldq, acts.s + i * acts.lds, acts.lds,
                                acts.sum + i * acts.ldsum, acts.ldsum};
                    tl.y = y + i * ldy + g * k.width;
                    tl.ldy = ldy;
                    k.tile(tl, f.sub, f.signed_q);
                }
            }
        }
    }
}

} // namespace qgemm
} // namespace dd::cpu
