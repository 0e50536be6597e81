// Flash attention on the tensor cores (mma.sync m16n8k16, 16-bit operands, F32 accumulation),
// the FlashAttention-2 scheme, head size 64: a block of 8 warps owns 128 queries of one (head,
// batch), each warp 16 of them with q in registers (128 queries share each key tile: half the
// L2 traffic per FLOP of 64); scores stay in registers, the online
// softmax runs in base 2, and the probabilities feed the second product straight from the score
// accumulators (their layout is the A-operand layout). Two ways to stage the 64-key tiles:
//   packed (the default): keys and values are first rounded to 16-bit rows of 128 bytes
//     (k_pack_heads), then each tile is copied to shared memory by cp.async while the previous
//     one is computed on (two buffers); V's fragments come from ldmatrix.trans;
//   in place (when the packed copy would not fit the scratch budget): every thread loads F32
//     rows, rounds them and stores K row-major and V transposed.
// The grouped form resolves each key row through the group table like the F32 kernel.
#include <cuda_bf16.h>
#include <cuda_fp16.h>

#include <algorithm>
#include <cmath>

#include "../env_choice.h"
#include "attention.cuh"
#include "cuda_backend.h"

namespace dd::cuda {
namespace {

constexpr int kWarps = 8, kThreads = 32 * kWarps, kTileQ = 16 * kWarps, kTileK = 64;
// Two blocks per SM (16 warps) caps the registers at 128 a thread; unbounded, ptxas took 134
// and one block fit.
constexpr int kBlocksPerSM = 2;
constexpr int kD = 64, kKS = kD / 16, kNO = kD / 8, kNS = kTileK / 8;  // k-steps of q kᵀ, n-tiles of o and s

template <class T>
struct Operand;
template <>
struct Operand<__nv_bfloat16> {
    static __device__ __forceinline__ uint32_t pack(float lo, float hi) {
        __nv_bfloat162 v = __floats2bfloat162_rn(lo, hi);
        return *reinterpret_cast<uint32_t*>(&v);
    }
    static __device__ __forceinline__ void mma(float c[4], const uint32_t a[4], uint32_t b0, uint32_t b1) {
        asm volatile("mma.sync.aligned.m16n8k16.row.col.f32.bf16.bf16.f32 {%0,%1,%2,%3}, {%4,%5,%6,%7}, {%8,%9}, "
                     "{%0,%1,%2,%3};"
                     : "+f"(c[0]), "+f"(c[1]), "+f"(c[2]), "+f"(c[3])
                     : "r"(a[0]), "r"(a[1]), "r"(a[2]), "r"(a[3]), "r"(b0), "r"(b1));
    }
};
template <>
struct Operand<__half> {
    static __device__ __forceinline__ uint32_t pack(float lo, float hi) {
        __half2 v = __floats2half2_rn(lo, hi);
        return *reinterpret_cast<uint32_t*>(&v);
    }
    static __device__ __forceinline__ void mma(float c[4], const uint32_t a[4], uint32_t b0, uint32_t b1) {
        asm volatile("mma.sync.aligned.m16n8k16.row.col.f32.f16.f16.f32 {%0,%1,%2,%3}, {%4,%5,%6,%7}, {%8,%9}, "
                     "{%0,%1,%2,%3};"
                     : "+f"(c[0]), "+f"(c[1]), "+f"(c[2]), "+f"(c[3])
                     : "r"(a[0]), "r"(a[1]), "r"(a[2]), "r"(a[3]), "r"(b0), "r"(b1));
    }
};

template <class T>
__device__ __forceinline__ void store2(T* dst, float lo, float hi) {
    *reinterpret_cast<uint32_t*>(dst) = Operand<T>::pack(lo, hi);
}

// ---- one warp's share: 16 queries (rows gq and gq + 8 of each fragment), the running state ----

struct WarpState {
    uint32_t qa[kKS][4];  // q as A fragments, pre-scaled by scale·log2(e)
    float o[kNO][4];      // unnormalised output
    float m0 = -INFINITY, m1 = -INFINITY, l0 = 0.0f, l1 = 0.0f;  // max and this lane's sum, rows gq / gq + 8
};

template <class T>
__device__ __forceinline__ void load_q(const AttnArgs& a, int b, int h, int64_t q0, int gq, int tq, WarpState& w) {
    const float qscale = a.scale * 1.4426950408889634f;
    const char* base = a.q + int64_t(b) * a.q_nb[3] + int64_t(h) * a.q_nb[1];
    const int64_t r0 = q0 + gq, r1 = q0 + gq + 8;
    const float* row0 = r0 < a.Lq ? reinterpret_cast<const float*>(base + r0 * a.q_nb[2]) : nullptr;
    const float* row1 = r1 < a.Lq ? reinterpret_cast<const float*>(base + r1 * a.q_nb[2]) : nullptr;
#pragma unroll
    for (int ks = 0; ks < kKS; ++ks) {
        const int c0 = ks * 16 + 2 * tq, c1 = c0 + 8;
        const float2 x00 = row0 ? *reinterpret_cast<const float2*>(row0 + c0) : make_float2(0, 0);
        const float2 x10 = row1 ? *reinterpret_cast<const float2*>(row1 + c0) : make_float2(0, 0);
        const float2 x01 = row0 ? *reinterpret_cast<const float2*>(row0 + c1) : make_float2(0, 0);
        const float2 x11 = row1 ? *reinterpret_cast<const float2*>(row1 + c1) : make_float2(0, 0);
        w.qa[ks][0] = Operand<T>::pack(x00.x * qscale, x00.y * qscale);
        w.qa[ks][1] = Operand<T>::pack(x10.x * qscale, x10.y * qscale);
        w.qa[ks][2] = Operand<T>::pack(x01.x * qscale, x01.y * qscale);
        w.qa[ks][3] = Operand<T>::pack(x11.x * qscale, x11.y * qscale);
    }
#pragma unroll
    for (int n = 0; n < kNO; ++n) w.o[n][0] = w.o[n][1] = w.o[n][2] = w.o[n][3] = 0.0f;
}

// s = q kᵀ for the tile's 64 keys, K row-major in shared memory at pitch P (a 32-bit load per
// B fragment register; ldmatrix.x4 would need a quarter of the loads, but ptxas then spills
// under the 128-register cap).
template <class T, int P>
__device__ __forceinline__ void scores(const WarpState& w, const T* K, int gq, int tq, float s[kNS][4]) {
#pragma unroll
    for (int n = 0; n < kNS; ++n) {
        s[n][0] = s[n][1] = s[n][2] = s[n][3] = 0.0f;
        const T* kr = K + (n * 8 + gq) * P + 2 * tq;
#pragma unroll
        for (int ks = 0; ks < kKS; ++ks) {
            const uint32_t b0 = *reinterpret_cast<const uint32_t*>(kr + ks * 16);
            const uint32_t b1 = *reinterpret_cast<const uint32_t*>(kr + ks * 16 + 8);
            Operand<T>::mma(s[n], w.qa[ks], b0, b1);
        }
    }
}

// 2^x on the special-function unit, subnormal results flushed to zero: the arguments are
// score - running maximum <= 0, and a probability under 2^-126 adds nothing to an F32 sum.
// (exp2f without -ftz adds a range fix-up around the same instruction.)
__device__ __forceinline__ float exp2_ftz(float x) {
    float y;
    asm("ex2.approx.ftz.f32 %0, %1;" : "=f"(y) : "f"(x));
    return y;
}

// Online softmax over one tile: keys from `left` on do not exist; s becomes the probabilities,
// o and the sums are rescaled to the new maximum.
__device__ __forceinline__ void softmax_tile(WarpState& w, float s[kNS][4], int64_t left, int tq) {
    if (left < kTileK) {
#pragma unroll
        for (int n = 0; n < kNS; ++n)
#pragma unroll
            for (int j = 0; j < 2; ++j)
                if (n * 8 + 2 * tq + j >= left) s[n][j] = s[n][2 + j] = -INFINITY;
    }
    float mx0 = w.m0, mx1 = w.m1;  // the row maximum over the quad of lanes that share a row
#pragma unroll
    for (int n = 0; n < kNS; ++n) {
        mx0 = fmaxf(mx0, fmaxf(s[n][0], s[n][1]));
        mx1 = fmaxf(mx1, fmaxf(s[n][2], s[n][3]));
    }
#pragma unroll
    for (int off = 1; off < 4; off <<= 1) {
        mx0 = fmaxf(mx0, __shfl_xor_sync(0xffffffffu, mx0, off));
        mx1 = fmaxf(mx1, __shfl_xor_sync(0xffffffffu, mx1, off));
    }
    const float c0 = exp2_ftz(w.m0 - mx0), c1 = exp2_ftz(w.m1 - mx1);  // 0 on the first tile
    w.m0 = mx0;
    w.m1 = mx1;
    w.l0 *= c0;
    w.l1 *= c1;
#pragma unroll
    for (int n = 0; n < kNO; ++n) {
        w.o[n][0] *= c0;
        w.o[n][1] *= c0;
        w.o[n][2] *= c1;
        w.o[n][3] *= c1;
    }
#pragma unroll
    for (int n = 0; n < kNS; ++n) {
        s[n][0] = exp2_ftz(s[n][0] - mx0);
        s[n][1] = exp2_ftz(s[n][1] - mx0);
        s[n][2] = exp2_ftz(s[n][2] - mx1);
        s[n][3] = exp2_ftz(s[n][3] - mx1);
        w.l0 += s[n][0] + s[n][1];  // this lane's share; the quad is summed at the end
        w.l1 += s[n][2] + s[n][3];
    }
}

// The probabilities of keys kk·16 .. kk·16 + 15 as an A fragment.
template <class T>
__device__ __forceinline__ void probabilities(const float s[kNS][4], int kk, uint32_t pa[4]) {
    pa[0] = Operand<T>::pack(s[2 * kk][0], s[2 * kk][1]);
    pa[1] = Operand<T>::pack(s[2 * kk][2], s[2 * kk][3]);
    pa[2] = Operand<T>::pack(s[2 * kk + 1][0], s[2 * kk + 1][1]);
    pa[3] = Operand<T>::pack(s[2 * kk + 1][2], s[2 * kk + 1][3]);
}

__device__ __forceinline__ void store_out(const AttnArgs& a, int b, int h, int64_t q0, int gq, int tq, WarpState& w) {
#pragma unroll
    for (int off = 1; off < 4; off <<= 1) {
        w.l0 += __shfl_xor_sync(0xffffffffu, w.l0, off);
        w.l1 += __shfl_xor_sync(0xffffffffu, w.l1, off);
    }
    const float inv0 = 1.0f / w.l0, inv1 = 1.0f / w.l1;
    const int64_t r0 = q0 + gq, r1 = q0 + gq + 8;
    float* out0 = a.out + ((int64_t(b) * a.Lq + r0) * a.H + h) * kD;
    float* out1 = a.out + ((int64_t(b) * a.Lq + r1) * a.H + h) * kD;
#pragma unroll
    for (int n = 0; n < kNO; ++n) {
        const int col = n * 8 + 2 * tq;
        if (r0 < a.Lq) *reinterpret_cast<float2*>(out0 + col) = make_float2(w.o[n][0] * inv0, w.o[n][1] * inv0);
        if (r1 < a.Lq) *reinterpret_cast<float2*>(out1 + col) = make_float2(w.o[n][2] * inv1, w.o[n][3] * inv1);
    }
}

// ---- staging in place: F32 rows loaded, rounded and stored by every thread ----

template <class T>
__global__ void __launch_bounds__(kThreads, kBlocksPerSM) k_flash_mma(AttnArgs a) {
    constexpr int KP = kD + 8;      // K row pitch (elements): fragment loads hit 32 distinct banks
    constexpr int VP = kTileK + 8;  // V^T row pitch
    __shared__ __align__(16) T sK[kTileK * KP];
    __shared__ __align__(16) T sVt[kD * VP];
    __shared__ const char* sKrow[kTileK];
    __shared__ const char* sVrow[kTileK];

    const int tid = threadIdx.x, warp = tid / 32, lane = tid % 32, gq = lane / 4, tq = lane % 4;
    const int h = blockIdx.y, b = blockIdx.z;
    const int64_t q0 = int64_t(blockIdx.x) * kTileQ + warp * 16;
    WarpState w;
    load_q<T>(a, b, h, q0, gq, tq, w);

    const int64_t total = int64_t(a.Lk) * a.ng;
    for (int64_t t0 = 0; t0 < total; t0 += kTileK) {
        __syncthreads();  // the previous tile is consumed
        stage_kv_rows(a, b, h, t0, kTileK, sKrow, sVrow);
        __syncthreads();
        // Stage: thread -> (key r, 4-column chunk c); zeros past the end (never NaN garbage).
        constexpr int CH = kD / 4;
        for (int e = tid; e < kTileK * CH; e += kThreads) {
            const int r = e % kTileK, c = e / kTileK;
            float4 kv = make_float4(0, 0, 0, 0), vv = kv;
            if (sKrow[r]) {
                kv = reinterpret_cast<const float4*>(sKrow[r])[c];
                vv = reinterpret_cast<const float4*>(sVrow[r])[c];
            }
            T* kd = sK + r * KP + 4 * c;
            store2(kd, kv.x, kv.y);
            store2(kd + 2, kv.z, kv.w);
            const float vs[4] = {vv.x, vv.y, vv.z, vv.w};
#pragma unroll
            for (int i = 0; i < 4; ++i) sVt[(4 * c + i) * VP + r] = T(vs[i]);
        }
        __syncthreads();

        float s[kNS][4];
        scores<T, KP>(w, sK, gq, tq, s);
        softmax_tile(w, s, total - t0, tq);
        // o += p v, v^T fragments from shared memory.
#pragma unroll
        for (int kk = 0; kk < kTileK / 16; ++kk) {
            uint32_t pa[4];
            probabilities<T>(s, kk, pa);
#pragma unroll
            for (int n = 0; n < kNO; ++n) {
                const T* vr = sVt + (n * 8 + gq) * VP + kk * 16 + 2 * tq;
                const uint32_t b0 = *reinterpret_cast<const uint32_t*>(vr);
                const uint32_t b1 = *reinterpret_cast<const uint32_t*>(vr + 8);
                Operand<T>::mma(w.o[n], pa, b0, b1);
            }
        }
    }
    store_out(a, b, h, q0, gq, tq, w);
}

// ---- staging packed: 16-bit rows copied by cp.async, double-buffered ----

// y[b][h][t][0..64) = x(0..64, h, t, b) rounded to T: one thread per 8 values (16 bytes out).
template <class T>
__global__ void k_pack_heads(const char* x, int64_t nb1, int64_t nb2, int64_t nb3, uint32_t H, uint32_t L,
                             uint32_t chunks, T* y) {
    for (uint32_t i = blockIdx.x * blockDim.x + threadIdx.x; i < chunks; i += gridDim.x * blockDim.x) {
        const uint32_t c = i % 8, row = i / 8, t = row % L, h = (row / L) % H, b = row / (L * H);
        const float4* src = reinterpret_cast<const float4*>(x + b * nb3 + h * nb1 + t * nb2) + 2 * c;
        const float4 lo = src[0], hi = src[1];
        uint4 out;
        out.x = Operand<T>::pack(lo.x, lo.y);
        out.y = Operand<T>::pack(lo.z, lo.w);
        out.z = Operand<T>::pack(hi.x, hi.y);
        out.w = Operand<T>::pack(hi.z, hi.w);
        reinterpret_cast<uint4*>(y)[i] = out;
    }
}

__device__ __forceinline__ void cp_async16(void* smem, const void* gmem, int src_bytes) {
    const unsigned s = unsigned(__cvta_generic_to_shared(smem));
    asm volatile("cp.async.cg.shared.global [%0], [%1], 16, %2;\n" ::"r"(s), "l"(gmem), "r"(src_bytes) : "memory");
}
__device__ __forceinline__ void cp_async_commit() { asm volatile("cp.async.commit_group;\n" ::: "memory"); }
template <int N>
__device__ __forceinline__ void cp_async_wait() { asm volatile("cp.async.wait_group %0;\n" ::"n"(N) : "memory"); }

// Four 8x8 16-bit matrices, transposed: lane l gives the address of row l % 8 of matrix l / 8.
__device__ __forceinline__ void ldmatrix_x4_trans(uint32_t r[4], const void* smem) {
    const unsigned s = unsigned(__cvta_generic_to_shared(smem));
    asm volatile("ldmatrix.sync.aligned.m8n8.x4.trans.shared.b16 {%0,%1,%2,%3}, [%4];\n"
                 : "=r"(r[0]), "=r"(r[1]), "=r"(r[2]), "=r"(r[3])
                 : "r"(s)
                 : "memory");
}

// a.k / a.v point at 16-bit rows of 64 values (k_pack_heads). K and V tiles are row-major in
// shared memory; V's B fragments come from ldmatrix.trans.
template <class T>
__global__ void __launch_bounds__(kThreads, kBlocksPerSM) k_flash_mma_packed(AttnArgs a) {
    constexpr int P = kD + 8;  // row pitch (elements): 144 bytes, conflict-free fragment loads
    __shared__ __align__(16) T sK[2][kTileK * P];
    __shared__ __align__(16) T sV[2][kTileK * P];

    const int tid = threadIdx.x, warp = tid / 32, lane = tid % 32, gq = lane / 4, tq = lane % 4;
    const int h = blockIdx.y, b = blockIdx.z;
    const int64_t q0 = int64_t(blockIdx.x) * kTileQ + warp * 16;
    const int64_t total = int64_t(a.Lk) * a.ng;

    // Tile t0 into buffer buf: row r = e / 8, 16-byte chunk e % 8 (8 lanes per 128-byte row).
    auto issue = [&](int64_t t0, int buf) {
        for (int e = tid; e < kTileK * 8; e += kThreads) {
            const int r = e / 8, c = e % 8;
            const char *kr = a.k, *vr = a.v;
            int bytes = 0;
            if (t0 + r < total) {
                kv_rows(a, b, h, t0 + r, &kr, &vr);
                kr += 16 * c;
                vr += 16 * c;
                bytes = 16;
            }
            cp_async16(&sK[buf][r * P + 8 * c], kr, bytes);  // bytes 0: zeros, nothing read
            cp_async16(&sV[buf][r * P + 8 * c], vr, bytes);
        }
        cp_async_commit();
    };
    issue(0, 0);
    WarpState w;
    load_q<T>(a, b, h, q0, gq, tq, w);

    // ldmatrix.trans matrix i = lane / 8 covers keys kk·16 + (i & 1)·8 + 0..7 and columns
    // np·16 + (i >> 1)·8 + 0..7: registers 0, 1 are the B fragment of n-tile 2·np, 2, 3 that of
    // n-tile 2·np + 1.
    const int mi = lane / 8, key_in = (mi & 1) * 8 + lane % 8, col_in = (mi >> 1) * 8;
    int buf = 0;
    for (int64_t t0 = 0; t0 < total; t0 += kTileK, buf ^= 1) {
        if (t0 + kTileK < total) {
            issue(t0 + kTileK, buf ^ 1);  // its buffer was released by the last iteration's barrier
            cp_async_wait<1>();
        } else {
            cp_async_wait<0>();
        }
        __syncthreads();

        float s[kNS][4];
        scores<T, P>(w, sK[buf], gq, tq, s);
        softmax_tile(w, s, total - t0, tq);
#pragma unroll
        for (int kk = 0; kk < kTileK / 16; ++kk) {
            uint32_t pa[4];
            probabilities<T>(s, kk, pa);
#pragma unroll
            for (int np = 0; np < kNO / 2; ++np) {
                uint32_t vb[4];
                ldmatrix_x4_trans(vb, sV[buf] + (kk * 16 + key_in) * P + np * 16 + col_in);
                Operand<T>::mma(w.o[2 * np], pa, vb[0], vb[1]);
                Operand<T>::mma(w.o[2 * np + 1], pa, vb[2], vb[3]);
            }
        }
        __syncthreads();  // this buffer is refilled two tiles on
    }
    store_out(a, b, h, q0, gq, tq, w);
}

bool aligned16(const void* p) { return (reinterpret_cast<uintptr_t>(p) & 15) == 0; }

void launch_flash_mma(const AttnArgs& a, int batch, Precision operand, cudaStream_t s) {
    const dim3 grid(unsigned((a.Lq + kTileQ - 1) / kTileQ), unsigned(a.H), unsigned(batch));
    if (operand == Precision::F16) k_flash_mma<__half><<<grid, kThreads, 0, s>>>(a);
    else k_flash_mma<__nv_bfloat16><<<grid, kThreads, 0, s>>>(a);
}

// Batches the packed copy of a (64, H, L, B) tensor holds: a broadcast (stride 0) is packed once.
int packed_batches(const int64_t nb[4], int B) { return nb[3] == 0 ? 1 : B; }

// x (64, H, L, B) F32 at byte strides nb -> packed 16-bit rows [b][h][t] of 128 bytes at y
// (packed_batches of them); x and nb are pointed at the copy.
template <class T>
void pack_heads(cudaStream_t s, const char*& x, int64_t nb[4], int H, int L, int B, T* y) {
    const int pb = packed_batches(nb, B);
    const uint32_t chunks = uint32_t(int64_t(pb) * H * L * 8);
    k_pack_heads<T><<<std::min<unsigned>(grid_for(chunks, 256), 65536u * 8), 256, 0, s>>>(
        x, nb[1], nb[2], nb[3], uint32_t(H), uint32_t(L), chunks, y);
    const int64_t row = 64 * sizeof(T);
    const int64_t packed[4] = {int64_t(sizeof(T)), row * L, row, nb[3] == 0 ? 0 : row * L * H};
    for (int i = 0; i < 4; ++i) nb[i] = packed[i];
    x = reinterpret_cast<const char*>(y);
}

template <class T>
void launch_flash_mma_packed(AttnArgs a, int kv_batch, int batch, cudaStream_t s) {
    const size_t per_batch = size_t(a.H) * a.Lk * 64 * sizeof(T);
    Scratch k(s, per_batch * packed_batches(a.k_nb, kv_batch)), v(s, per_batch * packed_batches(a.v_nb, kv_batch));
    pack_heads(s, a.k, a.k_nb, a.H, a.Lk, kv_batch, k.as<T>());
    pack_heads(s, a.v, a.v_nb, a.H, a.Lk, kv_batch, v.as<T>());
    const dim3 grid(unsigned((a.Lq + kTileQ - 1) / kTileQ), unsigned(a.H), unsigned(batch));
    k_flash_mma_packed<T><<<grid, kThreads, 0, s>>>(a);
}

} // namespace

bool flash_mma_supported(const AttnArgs& a) {
    if (a.D != 64) return false;
    if (!aligned16(a.q) || !aligned16(a.k) || !aligned16(a.v)) return false;
    for (int i = 1; i < 4; ++i)
        if (a.q_nb[i] % 16 || a.k_nb[i] % 16 || a.v_nb[i] % 16) return false;
    return a.q_nb[0] == 4 && a.k_nb[0] == 4 && a.v_nb[0] == 4;
}

static AttnStaging g_staging = env_choice<AttnStaging>("DD_CUDA_ATTN", {"packed", "inplace"});

void set_attention_staging(AttnStaging s) { g_staging = s; }
AttnStaging attention_staging() { return g_staging; }

void flash_mma(const AttnArgs& a, int kv_batch, int batch, Precision operand, cudaStream_t s) {
    // Packed keys and values take 2 x rows x 128 bytes of scratch (a 4 x 6 clip's global layers:
    // 106 MB).
    const int64_t rows = int64_t(kv_batch) * a.H * a.Lk;
    const bool packed = g_staging == AttnStaging::Packed ||
                        (g_staging == AttnStaging::Auto && size_t(2 * rows) * 64 * 2 <= kScratchBudget);
    if (!packed) launch_flash_mma(a, batch, operand, s);
    else if (operand == Precision::F16) launch_flash_mma_packed<__half>(a, kv_batch, batch, s);
    else launch_flash_mma_packed<__nv_bfloat16>(a, kv_batch, batch, s);
    DD_CUDA_LAUNCHED();
}

} // namespace dd::cuda
