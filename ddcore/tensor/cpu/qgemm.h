// Internal interface of the int8 dot-product GEMM for quantized weights (qgemm.cpp drives it,
// qgemm_<isa>.cpp hold the micro-kernels, qgemm_pack.cpp arranges the operands).
//
// Semantics (the scalar kernel is the reference; SIMD kernels differ only in f32 rounding):
//   Activations: each row is cut into blocks of 32; block b gets da = amax/127 and
//     qa[k] = round(x[k] * (1 / da)) in [-127, 127] (round halves away from zero, as ggml's Q8_0).
//   Weights: every block type is rewritten as sub-blocks of S values (S = 16 for Q6_K, else
//     32) with w[k] = dw * q[k] + cw, q[k] a small int8 (0..63, or -128..127 for Q8_0), dw and
//     cw f32 (e.g. Q4_0: q = nibble, dw = d, cw = -8d; Q4_K: dw = d*sc_j, cw = -dmin*m_j).
//   y[m][n] = bias[n] + sum over sub-blocks s of
//     (da_s * dw_s) * (sum_k qa[k] * q[k])  +  (da_s * sum_k qa[k]) * cw_s
//   where da_s is the scale of the 32-block holding sub-block s. The integer dot is exact.
#pragma once
#include <cstddef>
#include <cstdint>

#include "../dtype.h"

namespace dd::cpu::qgemm {

// How a weight type is rewritten (see top).
struct Format {
    int sub;           // S: values per sub-block (16 or 32)
    bool signed_q;     // q may be negative (Q8_0); else 0 <= q < 64
};
// False for types without an int8 form (F32, F16, BF16, I32).
bool has_format(DType t, Format* f);

// Quantized activations of M rows: row m's codes at q + m * ldq (K bytes, ldq >= K), its
// per-sub-block pairs (da_s, da_s * sum qa) at s + m * lds (2 floats per sub-block), and the
// integer sums sum qa per sub-block at sum + m * ldsum (the AVX-512 VNNI kernel's offset
// correction for signed weight codes; other kernels ignore them).
struct Acts {
    const int8_t* q;
    int64_t ldq;
    const float* s;
    int64_t lds;
    const int32_t* sum;
    int64_t ldsum;
};
// Quantizes one row of K floats (K a multiple of 32): codes into q, pairs for sub-blocks of
// `sub` values into s, and (if isum is not null) the integer code sums per sub-block into isum.
void quantize_row_q8(const float* x, int64_t K, int sub, int8_t* q, float* s, int32_t* isum = nullptr);

// Pre-arranged weights: columns in groups of `width`; group g starts at data + g * group_bytes
// and holds, per sub-block s, the codes as S/4 steps of [width columns][4 consecutive k]
// (so one vector load gives 4 k of every column), then width dw values, then width cw values
// (f32). Columns beyond N are zero (q, dw and cw).
struct PackedW {
    const uint8_t* data;
    int64_t group_bytes;
    int64_t sub_bytes;   // bytes per sub-block within a group: S * width + 8 * width
};
inline int64_t sub_bytes(int sub, int width) { return int64_t(sub) * width + 8 * int64_t(width); }
// Writes groups [g0, g1) of the N x K weight rows (row n at w + n * row_bytes) into dst;
// scratch holds pack_scratch_floats(K, width) floats. Must not throw (runs in parallel regions).
void pack_weights(DType t, const void* w, size_t row_bytes, int64_t N, int64_t K, int width,
                  int64_t g0, int64_t g1, uint8_t* dst, float* scratch);
inline size_t pack_scratch_floats(int64_t K, int width) { return size_t(width) * size_t(K) * 3 / 4 + 64; }

// One micro-tile: rows [0, rows) of the activations (already offset to the tile) times groups
// [0, groups) of the packed weights (offset too), over all `nsub` sub-blocks of K; writes
// y[i * ldy + j] = bias[j] + ... for i < rows, j < cols (cols <= groups * width; bias may be
// null). rows <= mr and groups <= gr of the kernel.
struct Tile {
    Acts a;
    const uint8_t* w;
    int64_t group_bytes;
    int64_t nsub;
    float* y;
    int64_t ldy;
    const float* bias;
    int rows, groups, cols;
};

struct Kernel {
    int width;        // columns per group
    int mr, gr;       // register tile: mr rows x gr groups
    // Sub-blocks of 32 or 16 (Format::sub), signed or unsigned codes; must not throw.
    void (*tile)(const Tile& t, int sub, bool signed_q);
    const char* name; // "avx512-vnni", "avx2", ... (dd-bench, test messages)
};

// y = x W^T + bias with W of a type that has_format; arguments checked by cpu::matmul.
void matmul(int64_t M, int64_t N, int64_t K, const float* x, int64_t ldx, const void* w, DType t,
            const float* bias, float* y, int64_t ldy);

// The kernel matmul runs now (active ISA; on Avx512 the VNNI one where vnni_active()).
Kernel active_kernel();

Kernel kernel_scalar();
#if defined(DD_ARCH_X86)
Kernel kernel_avx2();
Kernel kernel_avx512_vnni();  // qgemm_avx512.cpp: vpdpbusd (AVX-512 VNNI)
Kernel kernel_avx512bw();     // qgemm_bw_avx512.cpp: vpmaddubsw + vpmaddwd on zmm (AVX-512BW)
#endif
#if defined(DD_ARCH_ARM64)
Kernel kernel_neon();
#endif

} // namespace dd::cpu::qgemm
