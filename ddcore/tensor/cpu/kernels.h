// Raw CPU compute kernels: plain pointers and sizes, no graph types. The CPU backend calls them
// for graph nodes; tests call them directly against double-precision references.
// Each kernel picks its SIMD path from active_isa() at call time and parallelises with OpenMP
// over the thread count set by set_threads().
#pragma once
#include <cstdint>
#include <functional>
#include <iosfwd>

#include "../dtype.h"

namespace dd::cpu {

// ---- instruction-set dispatch -------------------------------------------------------------
enum class Isa { Scalar = 0, Avx2 = 1, Avx512 = 2, Neon = 3 };
bool isa_supported(Isa isa);      // compiled in and supported by this CPU
Isa best_isa();                   // best supported; env DD_ISA=scalar|avx2|avx512|neon caps it
Isa active_isa();                 // what kernels use now
void set_isa(Isa isa);            // force a path (tests); throws dd::Error if unsupported
const char* isa_name(Isa isa);

// AVX-512 VNNI (vpdpbusd): an extension within the Avx512 level, detected at run time (cpuid),
// that the int8 GEMM uses when present. vnni_enabled(): the CPU has it (with the Avx512 level)
// and it is not turned off (env DD_VNNI=0 at start-up, or set_vnni(false)); vnni_active():
// enabled and active_isa() is Avx512 (so DD_ISA=avx2 / set_isa(Avx2) turns it off too).
bool vnni_supported();
bool vnni_enabled();
bool vnni_active();
void set_vnni(bool on);           // tests, benchmarks; throws dd::Error for on without support
// The int8 GEMM micro-kernel matmul runs now: "avx512-vnni", "avx512bw", "avx2", "neon", "scalar".
const char* int8_kernel_name();
// AVX512_BF16 (vdpbf16ps), detected and switched like VNNI: bf16_dot_supported() the CPU has
// it with the Avx512 level; enabled unless env DD_BF16DOT=0 at start-up or set_bf16_dot(false)
// (then bf16 precision runs the f32 kernels on rounded operands, to compare); active: enabled
// and active_isa() is Avx512.
bool bf16_dot_supported();
bool bf16_dot_enabled();
bool bf16_dot_active();
void set_bf16_dot(bool on);       // tests, benchmarks; throws dd::Error for on without support

void set_threads(int n);          // n <= 0: all cores
int threads();
// The clock: nominal (/proc/cpuinfo, MHz; 0 if unknown; in a virtual machine often the base
// clock), measured (a chain of dependent integer adds timed on first use, ~10 ms; 0 where
// there is no such probe) and the one the peak uses (measured, else nominal). From it the f32
// peak of one core on `isa`: 2 FMA pipes x lanes x 2 FLOP per cycle. An estimate: wide SIMD
// may run at a lower clock than the integer chain measures.
double nominal_mhz();
double measured_mhz();
double clock_mhz();
double peak_gflops_per_core(Isa isa);
// Cores whose FMA pipes `threads` threads can use: two hyper-threads of one core share its
// pipes, so a 16-vCPU machine of 8 cores peaks at 8 cores' rate. physical_cores() counts the
// distinct (physical id, core id) pairs of /proc/cpuinfo among the CPUs this process may run
// on (every usable processor when the text has no core ids); count_physical_cores parses such
// a text, `usable` (null: all) saying which processor numbers count.
int count_physical_cores(std::istream& cpuinfo, const std::function<bool(long)>& usable = nullptr);
int physical_cores();
int peak_cores(int threads);

// ---- activations (contiguous float arrays; y may equal x) -----------------------------------
// Same values as dd::UnaryOp. The SIMD paths use fast exp / erf approximations (error below
// 2e-7 of max(|y|, 1)); the scalar path (DD_ISA=scalar) is the std:: reference.
enum class Activation : int32_t { Gelu, Relu, Silu, Exp, ExpP1, Sigmoid };
void activation(Activation f, const float* x, float* y, int64_t n);
// y = silu(gate) * up.
void swiglu(const float* gate, const float* up, float* y, int64_t n);

// ---- fused epilogues ----------------------------------------------------------------------
// Elementwise steps a matmul or convolution applies to its outputs while they are still in
// cache, instead of separate passes over memory: out = f(out), out + other, out * other.
// other is read at the output's flat index, or at index % period for a vector repeated over
// the output (period = its length; e.g. a LayerScale vector over the rows of a matmul).
// Add and Mul are commutative in IEEE arithmetic, so the result is bit-identical to running
// the steps as separate ops.
struct EpilogueStep {
    enum Kind : int32_t { Act, Add, Mul };
    Kind kind = Act;
    Activation act = Activation::Relu;
    const float* other = nullptr;
    int64_t period = 0;  // 0: other has the output's layout
};
struct Epilogue {
    static constexpr int kMaxSteps = 4;  // = kMaxFusedSteps (tensor/fusion.h)
    const float* origin = nullptr;  // the output's first element (flat index 0)
    int count = 0;
    EpilogueStep steps[kMaxSteps];
    // Runs the steps on the n contiguous outputs at c.
    void apply(float* c, int64_t n) const;
};

// ---- matrix multiplication ---------------------------------------------------------------
// y[m*ldy + n] = bias[n] + sum_k x[m*ldx + k] * W[n][k]   for m < M, n < N, then epi (if any)
// on each row of y (origin y).
// W holds N rows of K elements of `wtype` (F32, F16, BF16 or a block type), row i starting at
// byte i * dtype_row_bytes(wtype, K). bias may be null. x and y must not overlap.
void matmul(int64_t M, int64_t N, int64_t K,
            const float* x, int64_t ldx,
            const void* w, DType wtype,
            const float* bias,
            float* y, int64_t ldy,
            const Epilogue* epi = nullptr);

// Operand precision of matmul (any M; weights f32, f16, bf16, or block types on the dequantize
// path: the int8 GEMM keeps its own 8-bit activations). BF16: x and W rounded to bfloat16
// (nearest even), products summed in f32, as CUDA's bf16 precision does. Where
// bf16_dot_active() the GEMM runs vdpbf16ps on bf16 pairs (which flushes subnormal operands and
// results to zero); elsewhere the f32 kernels on rounded operands (the same numbers up to f32
// rounding, at f32 speed). Set per calling thread; the "cpu:bf16" backend sets it for its compute.
enum class MatmulPrecision { F32, BF16 };
void set_matmul_precision(MatmulPrecision p);
MatmulPrecision matmul_precision();

// Quantized weights (Q4_0 ... Q6_K) take one of two paths: dequantized to f32 while packing
// (the f32 GEMM), or the int8 GEMM (activations quantized on the fly to 8-bit blocks of 32,
// integer dot products; see tensor/cpu/qgemm.h). Auto picks int8 where it is measured faster
// (docs/quantization.md, Kernels); tests and benchmarks may force either.
enum class WeightPath { Auto, Int8, Dequant };
void set_weight_path(WeightPath p);
WeightPath weight_path();
// True if matmul with M rows of weights of type t runs the int8 GEMM now.
bool int8_matmul_used(DType t, int64_t M);

// ---- convolutions (NCHW, float activations, zero padding, groups 1, dilation 1) -----------
struct Conv2dShape {
    int64_t batch, cin, h, w;      // input
    int64_t cout, kh, kw;          // kernel
    int64_t stride_h, stride_w, pad_h, pad_w;
    int64_t out_h() const { return (h + 2 * pad_h - kh) / stride_h + 1; }
    int64_t out_w() const { return (w + 2 * pad_w - kw) / stride_w + 1; }
};
// weight: PyTorch layout (cout, cin, kh, kw) as cout rows of cin*kh*kw elements of wtype.
void conv2d(const Conv2dShape& s, const float* in, const void* w, DType wtype,
            const float* bias, float* out, const Epilogue* epi = nullptr);

// 3x3 stride-1 convolutions run Winograd F(2x2, 3x3) (16 products per channel pair instead of
// 36) where there are enough channels for it to pay (Auto), or either way when forced (tests,
// benchmarks); every other shape runs the GEMM paths.
enum class ConvPath { Auto, Gemm, Winograd };
void set_conv_path(ConvPath p);
ConvPath conv_path();

// ConvTranspose2d with kernel == stride == k and no padding (blocks do not overlap):
// out[n, co, k*y + a, k*x + b] = bias[co] + sum_ci in[n, ci, y, x] * W(ci, co, a, b).
// weight: cout*k*k rows of cin elements of wtype, row index (co*k + a)*k + b
// (the converter transposes PyTorch's (cin, cout, k, k) into this).
void conv_transpose2d_kxk(int64_t batch, int64_t cin, int64_t h, int64_t w,
                          int64_t cout, int64_t k,
                          const float* in, const void* wt, DType wtype,
                          const float* bias, float* out);

// ---- attention ---------------------------------------------------------------------------
// Strided view of a (batch, heads, tokens, dim) float tensor; dim is contiguous.
struct AttnView {
    const float* data;
    int64_t s_batch, s_head, s_tok;  // element strides
};
struct AttentionArgs {
    int64_t batch = 0, heads = 0, lq = 0, dim = 0;
    AttnView q{}, k{}, v{};
    // Keys/values of query batch b: the concatenation over g < n_groups of the lk tokens of
    // k/v batch groups[b*n_groups + g]. groups == nullptr means kv batch b, n_groups 1.
    int64_t lk = 0;
    const int32_t* groups = nullptr;
    int64_t n_groups = 1;
    float scale = 1.0f;              // usually dim^-0.5
    float* out = nullptr;            // (batch, heads, lq, dim) at the strides below
    int64_t o_s_batch = 0, o_s_head = 0, o_s_tok = 0;
};
// softmax(q kᵀ * scale) v, tiled with an online softmax: memory O(tile), never lq x lk.
void attention(const AttentionArgs& a);

} // namespace dd::cpu
