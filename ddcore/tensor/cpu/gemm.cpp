// Blocked GEMM driver (see gemm.h): packing of A and B, the loop nest around the micro-kernel,
// odd-shaped tiles, and the OpenMP split of a panel's work.
#include "gemm.h"

#include <omp.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>
#include <vector>

#include "../error.h"
#include "../quant.h"
#include "dequant_k.h"
#include "kernels.h"

namespace dd::cpu::gemm {

// ---- storage -------------------------------------------------------------------------------

namespace {

struct FreeFloats {
    void operator()(float* p) const { std::free(p); }
};

struct ThreadBuffers {
    std::unique_ptr<float, FreeFloats> data[int(Slot::Count)];
    size_t size[int(Slot::Count)] = {};
};

} // namespace

float* thread_buffer(Slot slot, size_t floats) {
    thread_local ThreadBuffers buffers;
    const int i = int(slot);
    if (floats > buffers.size[i] || !buffers.data[i]) {
        const size_t bytes = (std::max<size_t>(floats, 16) * sizeof(float) + 63) / 64 * 64;
        auto* p = static_cast<float*>(std::aligned_alloc(64, bytes));
        if (!p) throw std::bad_alloc();
        buffers.data[i].reset(p);
        buffers.size[i] = bytes / sizeof(float);
    }
    return buffers.data[i].get();
}

Workspace workspace(const Kernel& k, int threads) {
    Workspace ws;
    ws.packed_a = thread_buffer(Slot::PackedA, size_t(threads) * size_t(k.mc + k.mr) * size_t(k.kc));
    ws.scratch = thread_buffer(Slot::Scratch, size_t(threads) * size_t(std::max(k.mr, k.nr)) * size_t(k.kc));
    return ws;
}

// ---- packing -------------------------------------------------------------------------------

namespace {

// The packed panel (kc x width floats) as `ops` wants it; see Operands. Pairs are written in
// place: word (p, i) lands at p * width + i, which no later pair reads (they read rows >= 2p).
void finish_operands(Operands ops, float* dst, int width, int64_t kc) {
    if (ops == Operands::Bf16Rounded) {
        for (int64_t e = 0; e < kc * width; ++e) dst[e] = bf16_round(dst[e]);
        return;
    }
    for (int64_t p = 0; p < (kc + 1) / 2; ++p) {
        const float* even = dst + 2 * p * width;
        const float* odd = 2 * p + 1 < kc ? even + width : nullptr;
        float* out = dst + p * width;
        for (int i = 0; i < width; ++i) {
            const uint32_t word = uint32_t(fp32_to_bf16(even[i])) |
                                  uint32_t(odd ? fp32_to_bf16(odd[i]) : 0) << 16;
            std::memcpy(out + i, &word, sizeof word);
        }
    }
}

} // namespace

void pack_panel(const RowSource& src, int64_t r0, int rows, int width, int64_t k0, int64_t kc,
                float* dst, float* scratch, Operands ops) {
    const DTypeTraits& tr = dtype_traits(src.type);
    const size_t col_bytes = size_t(k0 / tr.block_size) * tr.block_bytes;
    const auto* base = static_cast<const unsigned char*>(src.data);
    const float* row[64];
    for (int r = 0; r < rows; ++r) {
        const unsigned char* s = base + size_t(r0 + r) * src.row_bytes + col_bytes;
        if (src.type == DType::F32) {
            row[r] = reinterpret_cast<const float*>(s);
        } else {
            dequantize_row_simd(src.type, s, scratch + r * kc, kc);
            row[r] = scratch + r * kc;
        }
    }
    int r = 0;
#if defined(__SSE2__)
    // Four rows at a time through 4 x 4 register transposes: 1.6-1.8x the element loop when
    // packing weights (measured, 16- and 6-row panels of a 4608 x 1536 matrix).
    for (; r + 4 <= rows; r += 4) {
        const float *a = row[r], *b = row[r + 1], *c = row[r + 2], *d = row[r + 3];
        int64_t k = 0;
        for (; k + 4 <= kc; k += 4) {
            __m128 x0 = _mm_loadu_ps(a + k), x1 = _mm_loadu_ps(b + k);
            __m128 x2 = _mm_loadu_ps(c + k), x3 = _mm_loadu_ps(d + k);
            _MM_TRANSPOSE4_PS(x0, x1, x2, x3);
            _mm_storeu_ps(dst + (k + 0) * width + r, x0);
            _mm_storeu_ps(dst + (k + 1) * width + r, x1);
            _mm_storeu_ps(dst + (k + 2) * width + r, x2);
            _mm_storeu_ps(dst + (k + 3) * width + r, x3);
        }
        for (; k < kc; ++k) {
            float* o = dst + k * width + r;
            o[0] = a[k], o[1] = b[k], o[2] = c[k], o[3] = d[k];
        }
    }
#endif
    for (int64_t k = 0; k < kc; ++k) {
        float* o = dst + k * width;
        for (int i = r; i < rows; ++i) o[i] = row[i][k];
        for (int i = rows; i < width; ++i) o[i] = 0.0f;
    }
    if (ops != Operands::F32) finish_operands(ops, dst, width, kc);
}

void pack_block(const RowSource& src, int64_t r0, int64_t rows, int mr, int64_t k0, int64_t kc,
                float* dst, float* scratch, Operands ops) {
    const RowPanels panels(rows, mr);
    for (int64_t p = 0; p < panels.count; ++p) {
        const int h = panels.height(p);
        pack_panel(src, r0 + panels.start(p), h, h, k0, kc, dst + panels.start(p) * kc, scratch, ops);
    }
}

void PackedPanelB::prepare(int64_t k0, int64_t kc, int tid, int nth) {
    const int64_t strips = (n_ + nr_ - 1) / nr_;
    const int64_t s0 = strips * tid / nth, s1 = strips * (tid + 1) / nth;
    float* scratch = scratch_ ? scratch_ + size_t(tid) * size_t(nr_) * size_t(kc_max_) : nullptr;
    for (int64_t s = s0; s < s1; ++s) pack_strip(s * nr_, k0, kc, buf_ + s * kc * nr_, scratch);
    if (tid == 0) kc_ = kc;  // read by strip() only after the barrier that follows
}

const float* PackedPanelB::strip(int64_t j0, int64_t, const int64_t** offsets) const {
    *offsets = nullptr;
    return buf_ + (j0 / nr_) * kc_ * nr_;
}

size_t prepacked_size(const Kernel&, int64_t M, int64_t K) { return size_t(M) * size_t(K); }

void prepack_a(const Kernel& kern, int nth, const RowSource& a, int64_t M, int64_t K, float* dst) {
    const int64_t mc = std::min(kern.mc, M);
    const int64_t m_blocks = (M + mc - 1) / mc, k_blocks = (K + kern.kc - 1) / kern.kc;
    float* const scratch = thread_buffer(Slot::PrepackScratch, size_t(nth) * size_t(kern.mr) * size_t(kern.kc));
#pragma omp parallel for schedule(static) num_threads(nth) if (nth > 1)
    for (int64_t item = 0; item < k_blocks * m_blocks; ++item) {
        const int64_t k0 = (item / m_blocks) * kern.kc, i0 = (item % m_blocks) * mc;
        const int64_t kc = std::min(kern.kc, K - k0);
        float* s = scratch + size_t(omp_get_thread_num()) * size_t(kern.mr * kern.kc);
        pack_block(a, i0, std::min(mc, M - i0), kern.mr, k0, kc, dst + k0 * M + i0 * kc, s, kern.operands);
    }
}

// ---- tiles ---------------------------------------------------------------------------------

namespace {

constexpr int kMaxTile = 16 * 64;  // rows x columns of the largest register tile (mr <= 16, nr <= 64)

struct PanelContext {
    const Kernel* kern;
    const PanelOutput* out;
    int64_t n;
};

// One tile at rows [i, i + rows) and panel columns [j0, j0 + nr): straight into C when those
// columns are one run of memory, else through a local tile that is gathered and scattered.
// After the last k block (`last`) the epilogue runs on the tile's outputs, still in L1.
void run_tile(const PanelContext& ctx, TileArgs& t, int64_t i, int64_t j0, bool last) {
    const Kernel& kern = *ctx.kern;
    const PanelOutput& out = *ctx.out;
    const int nr = kern.nr;
    t.row_init = out.row_bias ? out.row_bias + i : nullptr;

    if (j0 + nr <= ctx.n && out.cols->run(j0) >= nr) {
        t.c = out.base + i * out.ldc + out.cols->offset(j0);
        t.ldc = out.ldc;
        t.col_init = out.col_bias ? out.col_bias + j0 : nullptr;
        kern.tile(t);
        if (last && out.epi)
            for (int r = 0; r < t.rows; ++r) out.epi->apply(t.c + r * t.ldc, nr);
        return;
    }

    alignas(64) float tile[kMaxTile];
    alignas(64) float col_init[64];
    int64_t off[64];
    for (int j = 0; j < nr; ++j) {
        off[j] = j0 + j < ctx.n ? out.cols->offset(j0 + j) : -1;
        col_init[j] = out.col_bias && off[j] >= 0 ? out.col_bias[j0 + j] : 0.0f;
    }
    if (t.accumulate) {
        for (int r = 0; r < t.rows; ++r) {
            const float* c = out.base + (i + r) * out.ldc;
            for (int j = 0; j < nr; ++j) tile[r * nr + j] = off[j] >= 0 ? c[off[j]] : 0.0f;
        }
    }
    t.c = tile;
    t.ldc = nr;
    t.col_init = out.col_bias ? col_init : nullptr;
    kern.tile(t);
    for (int r = 0; r < t.rows; ++r) {
        float* c = out.base + (i + r) * out.ldc;
        for (int j = 0; j < nr; ++j)
            if (off[j] >= 0) c[off[j]] = tile[r * nr + j];
        if (!last || !out.epi) continue;
        for (int j = 0, end; j < nr; j = end) {  // runs of consecutive offsets
            for (end = j + 1; end < nr && off[j] >= 0 && off[end] == off[end - 1] + 1;) ++end;
            if (off[j] >= 0) out.epi->apply(c + off[j], end - j);
        }
    }
}

} // namespace

void gemm_panel(const Kernel& kern, int nth, const ASource& a, int64_t M, int64_t K, PanelB& b,
                int64_t n, const PanelOutput& out, const Workspace& ws) {
    if (M <= 0 || n <= 0 || K <= 0) return;
    const int mr = kern.mr, nr = kern.nr;
    const int64_t mc = std::min(kern.mc, M);
    const int64_t m_blocks = (M + mc - 1) / mc;
    const int64_t strips = (n + nr - 1) / nr;
    // Split the columns too when there are few row blocks, so every thread gets several items
    // and the dynamic schedule can even out the threads' speeds. Each item packs its A block,
    // so only prepacked A affords many small items.
    const int64_t items_wanted = (a.packed ? 16 : 4) * nth;
    int64_t chunks = std::clamp<int64_t>((items_wanted + m_blocks - 1) / m_blocks, 1, strips);
    const int64_t strips_per_chunk = (strips + chunks - 1) / chunks;
    chunks = (strips + strips_per_chunk - 1) / strips_per_chunk;
    const int64_t items = m_blocks * chunks;
    const int64_t sweep_strips = std::max<int64_t>(1, kern.sweep / nr);
    const PanelContext ctx{&kern, &out, n};

    // Tiles of one item (row block ib, column chunk) for the k block [k0, k0 + kc).
    auto run_item = [&](int64_t item, int64_t k0, int64_t kc, float* own_a, float* scratch,
                        int64_t& packed_block) {
        const int64_t ib = item / chunks, chunk = item % chunks;
        const int64_t i0 = ib * mc, rows = std::min(mc, M - i0);
        const float* a_block;
        if (a.packed) {
            a_block = a.packed + k0 * M + i0 * kc;
        } else {
            const int64_t key = ib * (K + 1) + k0;  // which block own_a holds
            if (key != packed_block) pack_block(a.rows, i0, rows, mr, k0, kc, own_a, scratch, kern.operands);
            packed_block = key;
            a_block = own_a;
        }
        const RowPanels panels(rows, mr);
        const int64_t s_end = std::min(strips, (chunk + 1) * strips_per_chunk);
        for (int64_t s0 = chunk * strips_per_chunk; s0 < s_end; s0 += sweep_strips) {
            const int64_t s1 = std::min(s_end, s0 + sweep_strips);
            for (int64_t p = 0; p < panels.count; ++p) {
                TileArgs t;
                t.kc = kc;
                t.a = a_block + panels.start(p) * kc;
                t.rows = panels.height(p);
                t.accumulate = k0 > 0;
                for (int64_t s = s0; s < s1; ++s) {
                    t.b = b.strip(s * nr, k0, &t.b_offsets);
                    run_tile(ctx, t, i0 + panels.start(p), s * nr, k0 + kc >= K);
                }
            }
        }
    };
    const bool per_block = b.per_block();

#pragma omp parallel num_threads(nth) if (nth > 1)
    {
        const int tid = omp_get_thread_num(), team = omp_get_num_threads();
        float* own_a = ws.packed_a + size_t(tid) * size_t(kern.mc + mr) * size_t(kern.kc);
        float* scratch = ws.scratch + size_t(tid) * size_t(std::max(mr, nr)) * size_t(kern.kc);
        int64_t packed_block = -1;
        if (per_block) {
            for (int64_t k0 = 0; k0 < K; k0 += kern.kc) {
                const int64_t kc = std::min(kern.kc, K - k0);
                b.prepare(k0, kc, tid, team);
#pragma omp barrier
#pragma omp for schedule(dynamic, 1)
                for (int64_t item = 0; item < items; ++item) run_item(item, k0, kc, own_a, scratch, packed_block);
                // the implied barrier keeps B in place until every thread is done with it
            }
        } else {
            b.prepare(0, K, tid, team);
#pragma omp barrier
            // An item's tiles stay with one thread through all k blocks, so the blocks need no
            // barriers between them.
#pragma omp for schedule(dynamic, 1)
            for (int64_t item = 0; item < items; ++item)
                for (int64_t k0 = 0; k0 < K; k0 += kern.kc)
                    run_item(item, k0, std::min(kern.kc, K - k0), own_a, scratch, packed_block);
        }
    }
}

void check_weight_type(const char* op, DType type, int64_t row_len, const void* rows) {
    if (!dtype_is_known(uint32_t(type)))
        fail("%s: unknown weight type id %u", op, unsigned(type));
    if (type == DType::I32)
        fail("%s: weights of type i32 cannot be multiplied; expected f32, f16, bf16 or a block type", op);
    const DTypeTraits& tr = dtype_traits(type);
    if (row_len % tr.block_size != 0)
        fail("%s: weight rows of %lld elements are not a multiple of the %s block size %lld",
             op, (long long)row_len, tr.name, (long long)tr.block_size);
    // Convert one block here, where an error can still be thrown: inside the parallel region
    // a type the converter does not handle would end the program instead.
    if (type != DType::F32 && rows && row_len > 0) {
        std::vector<float> block(size_t(tr.block_size));
        dequantize_row(type, rows, block.data(), tr.block_size);
    }
}

// ---- kernel choice -------------------------------------------------------------------------

namespace {
int64_t g_mc = 0, g_kc = 0, g_nc = 0, g_sweep = 0;
}

void override_blocking(int64_t mc, int64_t kc, int64_t nc, int64_t sweep) {
    g_mc = mc;
    g_kc = kc;
    g_nc = nc;
    g_sweep = sweep;
}

Kernel active_kernel(int64_t K, DType weights, Product product) {
    Kernel k;
    switch (active_isa()) {
#if defined(DD_ARCH_X86)
    case Isa::Avx512: k = kernel_avx512(); break;
    case Isa::Avx2: k = kernel_avx2(); break;
#endif
#if defined(DD_ARCH_ARM64)
    case Isa::Neon: k = kernel_neon(); break;
#endif
    default: k = kernel_scalar(); break;
    }
    if (product == Product::Matmul) {
        k.kc = k.kc_matmul;
        // Matmul only: its B is always packed, and the bf16 tile has no b_offsets form.
        if (matmul_precision() == MatmulPrecision::BF16) {
            k.operands = Operands::Bf16Rounded;
#if defined(DD_ARCH_X86)
            if (bf16_dot_active()) {
                k.tile = tile_avx512_bf16();
                k.operands = Operands::Bf16Pairs;
            }
#endif
        }
    }
    if (g_mc > 0) k.mc = round_up(g_mc, k.mr);
    const int64_t align = std::max<int64_t>(32, dtype_traits(weights).block_size);
    k.kc = round_up(g_kc > 0 ? g_kc : k.kc, align);
    if (g_nc > 0) k.nc = round_up(g_nc, k.nr);
    if (g_sweep > 0) k.sweep = round_up(g_sweep, k.nr);
    const int64_t blocks = std::max<int64_t>(1, (K + k.kc - 1) / k.kc);
    k.kc = std::min(k.kc, round_up((K + blocks - 1) / blocks, align));
    return k;
}

} // namespace dd::cpu::gemm
