// Internal cache-blocked GEMM driver shared by matmul and the convolutions (GotoBLAS/BLIS
// scheme): C[M x n] (+)= A[M x K] * B[K x n] for one panel of n columns of B.
//   A: M rows of K elements of any dtype, packed per mc x kc block (converted to f32 there).
//   B: supplied by a PanelB, which either packs kc x n into nr-wide strips or exposes data the
//      micro-kernel can read in place through per-k offsets (stride-1 convolutions).
//   C: rows ldc apart; a ColumnMap places panel column j at offset col(j) within a row, or drops
//      it (-1), so one panel can write into NCHW images, skip padding columns, etc.
// Threads share the B panel and split the work over blocks of M and chunks of the panel's
// columns. Nothing inside the parallel region throws: callers validate and allocate first.
#pragma once
#include <algorithm>
#include <cstddef>
#include <cstdint>

#include "../dtype.h"
#include "kernels.h"
#include "matmul_kernel.h"

namespace dd::cpu::gemm {

// Scratch memory kept per calling thread from one call to the next, so that large products
// do not take fresh pages from the OS every time (page faults and the kernel's zeroing cost a
// few percent of a 100 ms convolution). One buffer per slot, 64-byte aligned, contents
// undefined. Request each slot once per call, outside parallel regions (may throw
// std::bad_alloc); a later request for the same slot may move it.
enum class Slot { PackedA, Scratch, PanelB, PanelScratch, Rows, Prepack, PrepackScratch, Copy,
                  StagingIn, StagingOut, QWeights, QActs, QActScales, QActSums, WinogradInput,
                  WinogradProducts, Count };
float* thread_buffer(Slot slot, size_t floats);

// M rows of K elements of `type`; row i starts at data + i * row_bytes.
struct RowSource {
    const void* data = nullptr;
    size_t row_bytes = 0;
    DType type = DType::F32;
};

// Packs rows [r0, r0 + rows) x columns [k0, k0 + kc) of src as one panel of `width` >= rows
// rows: element (k, r) at dst[k * width + r], rows from `rows` to `width` zero. k0 and kc must
// be multiples of the block size except where k0 + kc is the row end. scratch holds rows * kc
// floats (used for non-F32 rows). width <= 64. `ops` other than F32 then rewrites the panel
// in place as the kernel reads it (Operands in matmul_kernel.h).
void pack_panel(const RowSource& src, int64_t r0, int rows, int width, int64_t k0, int64_t kc,
                float* dst, float* scratch, Operands ops = Operands::F32);

// A block of rows cut into panels of at most mr rows, as even as possible (32 rows with
// mr 14: 11 + 11 + 10, not 14 + 14 + 4, so no panel runs a thin, slow tile). Panel p holds
// rows [start(p), start(p) + height(p)) and is packed at block + start(p) * kc.
struct RowPanels {
    int64_t count, base, extra;
    RowPanels(int64_t rows, int mr)
        : count((rows + mr - 1) / mr), base(rows / count), extra(rows % count) {}
    int64_t start(int64_t p) const { return p * base + std::min(p, extra); }
    int height(int64_t p) const { return int(base + (p < extra ? 1 : 0)); }
};
// Packs an A block (rows [r0, r0 + rows), k block [k0, k0 + kc)) as RowPanels of mr.
void pack_block(const RowSource& src, int64_t r0, int64_t rows, int mr, int64_t k0, int64_t kc,
                float* dst, float* scratch, Operands ops = Operands::F32);

// The B side of one panel of n columns.
class PanelB {
public:
    virtual ~PanelB() = default;
    // True if B is rebuilt for every k block (packing into a shared buffer: the threads then
    // wait for each other around every block). False if prepare runs once, with k0 = 0 and
    // kc = K; each thread then takes its tiles through all k blocks with no waiting.
    virtual bool per_block() const = 0;
    // Make rows [k0, k0 + kc) available. Called by every thread (tid of nth) of the region,
    // with a barrier after it; must not throw.
    virtual void prepare(int64_t k0, int64_t kc, int tid, int nth) = 0;
    // Start of the strip of nr columns at j0 for the k block at k0 (for per_block panels, the
    // block prepared last); *offsets gets the per-k offsets (already advanced to k0) or null
    // for the packed k*nr layout.
    virtual const float* strip(int64_t j0, int64_t k0, const int64_t** offsets) const = 0;
};

// Packed B for a block of k: kc x n in nr-wide strips, strip s at buffer + s * kc * nr.
// Threads split the strips; subclasses fill one in pack_strip.
class PackedPanelB : public PanelB {
public:
    // buffer: kc_max * round_up(n, nr) floats; scratch: null, or threads * nr * kc_max floats
    // handed to pack_strip (one slice per thread).
    PackedPanelB(int64_t n, int nr, int64_t kc_max, float* buffer, float* scratch)
        : n_(n), nr_(nr), kc_max_(kc_max), buf_(buffer), scratch_(scratch) {}
    bool per_block() const override { return true; }
    void prepare(int64_t k0, int64_t kc, int tid, int nth) override;
    const float* strip(int64_t j0, int64_t k0, const int64_t** offsets) const override;

protected:
    // Fill dst[k * nr + j] (k < kc, j < nr) for columns [j0, j0 + nr) of the panel; columns at
    // or beyond n must be zero.
    virtual void pack_strip(int64_t j0, int64_t k0, int64_t kc, float* dst, float* scratch) const = 0;
    int64_t n_;
    int nr_;

private:
    int64_t kc_max_;
    float* buf_;
    float* scratch_;
    int64_t kc_ = 0;
};

// Output column placement for a panel (see top).
class ColumnMap {
public:
    virtual ~ColumnMap() = default;
    virtual int64_t offset(int64_t j) const = 0;  // -1: discard column j
    // How many columns from j on (j included) sit at offsets offset(j), offset(j) + 1, ...
    // (0 if column j is discarded). Tiles within such a run are written in place.
    virtual int64_t run(int64_t j) const = 0;
};

struct PanelOutput {
    float* base = nullptr;
    int64_t ldc = 0;                  // distance between rows of C
    const ColumnMap* cols = nullptr;  // panel column j -> offset within a row
    const float* row_bias = nullptr;  // M values or null
    const float* col_bias = nullptr;  // n values (panel columns) or null
    const Epilogue* epi = nullptr;    // run on each tile's outputs after its last k block
};

// Per-call scratch for gemm_panel (slots PackedA and Scratch), reused for every panel of a call.
struct Workspace {
    float* packed_a;  // threads * (mc + mr) * kc
    float* scratch;   // threads * max(mr, nr) * kc (dequantised rows)
};
Workspace workspace(const Kernel& k, int threads);

// The A operand: rows packed block by block as needed, or all of A packed up front by
// prepack_a (worth it when A is small and used by many panels, e.g. convolution weights).
struct ASource {
    RowSource rows;
    const float* packed = nullptr;
};
// Floats prepack_a writes for an M x K operand.
size_t prepacked_size(const Kernel& kern, int64_t M, int64_t K);
// Packs all of A: block (i0, k0) (rows from i0 = a multiple of mc, the k block at k0) at
// dst + k0 * M + i0 * kc, laid out as pack_block does. Runs on nth threads.
void prepack_a(const Kernel& kern, int nth, const RowSource& a, int64_t M, int64_t K, float* dst);

// C (+)= A * B for one panel; ws must be reserved for kern and nth threads.
void gemm_panel(const Kernel& kern, int nth, const ASource& a, int64_t M, int64_t K,
                PanelB& b, int64_t n, const PanelOutput& out, const Workspace& ws);

// Micro-kernel and blocking of the active ISA for products of depth K with weights of type
// `weights`: kc is a whole number of the type's blocks (and of 32), evened out so the k blocks
// are of similar size (1152 = 3 x 384 rather than 512 + 512 + 128). A matmul starts from
// the kernel's kc_matmul, a convolution from its kc; a matmul under MatmulPrecision::BF16
// gets bf16 operands (the AVX512_BF16 tile where bf16_dot_active()).
enum class Product { Matmul, Conv };
Kernel active_kernel(int64_t K, DType weights, Product product);
// Tuning hook for tests and timing: overrides the blocking of every kernel (0 keeps the default).
void override_blocking(int64_t mc, int64_t kc, int64_t nc, int64_t sweep = 0);

// Throws a dd::Error naming `op` unless rows of row_len elements of `type` can feed the GEMM
// (a float or block type the converters handle, row_len a multiple of its block size).
// `rows` (may be null) is the first weight row, used for a trial conversion.
void check_weight_type(const char* op, DType type, int64_t row_len, const void* rows);

inline int64_t round_up(int64_t x, int64_t m) { return (x + m - 1) / m * m; }

} // namespace dd::cpu::gemm
