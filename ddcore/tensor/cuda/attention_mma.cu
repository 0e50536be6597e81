// Flash attention on the tensor cores (mma.sync m16n8k16, 16-bit operands, F32 accumulation),
// the FlashAttention-2 scheme: a block of 4 warps owns 64 queries of one (head, batch), each
// warp 16 of them with q in registers; key/value tiles of 64 rows are staged in shared memory
// as 16-bit values (K row-major, V transposed, so every fragment is one 32-bit load); scores
// stay in registers, the online softmax runs in base 2, and the probabilities feed the second
// product straight from the score accumulators (their layout is the A-operand layout).
//   Inputs are the graph's F32 tensors, rounded to 16 bits when staged; the grouped form
// resolves each key row through the group table like the F32 kernel.
#include <cuda_bf16.h>
#include <cuda_fp16.h>

#include <cmath>

#include "attention.cuh"

namespace dd::cuda {
namespace {

constexpr int kWarps = 4, kThreads = 32 * kWarps, kTileQ = 16 * kWarps, kTileK = 64;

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

template <class T, int D>
__global__ void __launch_bounds__(kThreads) k_flash_mma(AttnArgs a) {
    constexpr int KP = D + 8;       // K row pitch (elements): fragment loads hit 32 distinct banks
    constexpr int VP = kTileK + 8;  // V^T row pitch
    constexpr int KS = D / 16;      // k-steps of q kᵀ
    constexpr int NO = D / 8;       // n-tiles of the output
    __shared__ __align__(16) T sK[kTileK * KP];
    __shared__ __align__(16) T sVt[D * VP];
    __shared__ const char* sKrow[kTileK];
    __shared__ const char* sVrow[kTileK];

    const int tid = threadIdx.x, warp = tid / 32, lane = tid % 32, gq = lane / 4, tq = lane % 4;
    const int h = blockIdx.y, b = blockIdx.z;
    const int64_t q0 = int64_t(blockIdx.x) * kTileQ + warp * 16;

    // q fragments (A operand), pre-multiplied by scale·log2(e) so the softmax runs on exp2.
    const float qscale = a.scale * 1.4426950408889634f;
    uint32_t qa[KS][4];
    {
        const char* base = a.q + int64_t(b) * a.q_nb[3] + int64_t(h) * a.q_nb[1];
        const int64_t r0 = q0 + gq, r1 = q0 + gq + 8;
        const float* row0 = r0 < a.Lq ? reinterpret_cast<const float*>(base + r0 * a.q_nb[2]) : nullptr;
        const float* row1 = r1 < a.Lq ? reinterpret_cast<const float*>(base + r1 * a.q_nb[2]) : nullptr;
#pragma unroll
        for (int ks = 0; ks < KS; ++ks) {
            const int c0 = ks * 16 + 2 * tq, c1 = c0 + 8;
            float2 x00 = row0 ? *reinterpret_cast<const float2*>(row0 + c0) : make_float2(0, 0);
            float2 x10 = row1 ? *reinterpret_cast<const float2*>(row1 + c0) : make_float2(0, 0);
            float2 x01 = row0 ? *reinterpret_cast<const float2*>(row0 + c1) : make_float2(0, 0);
            float2 x11 = row1 ? *reinterpret_cast<const float2*>(row1 + c1) : make_float2(0, 0);
            qa[ks][0] = Operand<T>::pack(x00.x * qscale, x00.y * qscale);
            qa[ks][1] = Operand<T>::pack(x10.x * qscale, x10.y * qscale);
            qa[ks][2] = Operand<T>::pack(x01.x * qscale, x01.y * qscale);
            qa[ks][3] = Operand<T>::pack(x11.x * qscale, x11.y * qscale);
        }
    }

    float o[NO][4];
#pragma unroll
    for (int n = 0; n < NO; ++n) o[n][0] = o[n][1] = o[n][2] = o[n][3] = 0.0f;
    float m0 = -INFINITY, m1 = -INFINITY, l0 = 0.0f, l1 = 0.0f;  // rows gq and gq + 8

    const int64_t total = int64_t(a.Lk) * a.ng;
    for (int64_t t0 = 0; t0 < total; t0 += kTileK) {
        __syncthreads();  // the previous tile is consumed
        stage_kv_rows(a, b, h, t0, kTileK, sKrow, sVrow);
        __syncthreads();
        // Stage: thread -> (key r, 4-column chunk c); zeros past the end (never NaN garbage).
        constexpr int CH = D / 4;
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
            for (int i = 0; i < 4; ++i) {
                const float x = vs[i];
                sVt[(4 * c + i) * VP + r] = T(x);
            }
        }
        __syncthreads();

        // s = q kᵀ for this warp's 16 queries x 64 keys.
        float s[kTileK / 8][4];
#pragma unroll
        for (int n = 0; n < kTileK / 8; ++n) {
            s[n][0] = s[n][1] = s[n][2] = s[n][3] = 0.0f;
            const T* kr = sK + (n * 8 + gq) * KP + 2 * tq;
#pragma unroll
            for (int ks = 0; ks < KS; ++ks) {
                const uint32_t b0 = *reinterpret_cast<const uint32_t*>(kr + ks * 16);
                const uint32_t b1 = *reinterpret_cast<const uint32_t*>(kr + ks * 16 + 8);
                Operand<T>::mma(s[n], qa[ks], b0, b1);
            }
        }
        const int64_t left = total - t0;
        if (left < kTileK) {
#pragma unroll
            for (int n = 0; n < kTileK / 8; ++n)
#pragma unroll
                for (int j = 0; j < 2; ++j)
                    if (n * 8 + 2 * tq + j >= left) s[n][j] = s[n][2 + j] = -INFINITY;
        }

        // Online softmax: the row maximum over the quad of lanes that share a row.
        float mx0 = m0, mx1 = m1;
#pragma unroll
        for (int n = 0; n < kTileK / 8; ++n) {
            mx0 = fmaxf(mx0, fmaxf(s[n][0], s[n][1]));
            mx1 = fmaxf(mx1, fmaxf(s[n][2], s[n][3]));
        }
#pragma unroll
        for (int off = 1; off < 4; off <<= 1) {
            mx0 = fmaxf(mx0, __shfl_xor_sync(0xffffffffu, mx0, off));
            mx1 = fmaxf(mx1, __shfl_xor_sync(0xffffffffu, mx1, off));
        }
        const float c0 = exp2f(m0 - mx0), c1 = exp2f(m1 - mx1);  // 0 on the first tile
        m0 = mx0;
        m1 = mx1;
        l0 *= c0;
        l1 *= c1;
#pragma unroll
        for (int n = 0; n < NO; ++n) {
            o[n][0] *= c0;
            o[n][1] *= c0;
            o[n][2] *= c1;
            o[n][3] *= c1;
        }
#pragma unroll
        for (int n = 0; n < kTileK / 8; ++n) {
            s[n][0] = exp2f(s[n][0] - mx0);
            s[n][1] = exp2f(s[n][1] - mx0);
            s[n][2] = exp2f(s[n][2] - mx1);
            s[n][3] = exp2f(s[n][3] - mx1);
            l0 += s[n][0] + s[n][1];  // this lane's share; the quad is summed at the end
            l1 += s[n][2] + s[n][3];
        }

        // o += p v: p from the score accumulators, v^T fragments from shared memory.
#pragma unroll
        for (int kk = 0; kk < kTileK / 16; ++kk) {
            uint32_t pa[4];
            pa[0] = Operand<T>::pack(s[2 * kk][0], s[2 * kk][1]);
            pa[1] = Operand<T>::pack(s[2 * kk][2], s[2 * kk][3]);
            pa[2] = Operand<T>::pack(s[2 * kk + 1][0], s[2 * kk + 1][1]);
            pa[3] = Operand<T>::pack(s[2 * kk + 1][2], s[2 * kk + 1][3]);
#pragma unroll
            for (int n = 0; n < NO; ++n) {
                const T* vr = sVt + (n * 8 + gq) * VP + kk * 16 + 2 * tq;
                const uint32_t b0 = *reinterpret_cast<const uint32_t*>(vr);
                const uint32_t b1 = *reinterpret_cast<const uint32_t*>(vr + 8);
                Operand<T>::mma(o[n], pa, b0, b1);
            }
        }
    }

#pragma unroll
    for (int off = 1; off < 4; off <<= 1) {
        l0 += __shfl_xor_sync(0xffffffffu, l0, off);
        l1 += __shfl_xor_sync(0xffffffffu, l1, off);
    }
    const float inv0 = 1.0f / l0, inv1 = 1.0f / l1;
    const int64_t r0 = q0 + gq, r1 = q0 + gq + 8;
    float* out0 = a.out + ((int64_t(b) * a.Lq + r0) * a.H + h) * D;
    float* out1 = a.out + ((int64_t(b) * a.Lq + r1) * a.H + h) * D;
#pragma unroll
    for (int n = 0; n < NO; ++n) {
        const int col = n * 8 + 2 * tq;
        if (r0 < a.Lq) *reinterpret_cast<float2*>(out0 + col) = make_float2(o[n][0] * inv0, o[n][1] * inv0);
        if (r1 < a.Lq) *reinterpret_cast<float2*>(out1 + col) = make_float2(o[n][2] * inv1, o[n][3] * inv1);
    }
}

bool aligned16(const void* p) { return (reinterpret_cast<uintptr_t>(p) & 15) == 0; }

} // namespace

bool flash_mma_supported(const AttnArgs& a) {
    if (a.D != 64) return false;
    if (!aligned16(a.q) || !aligned16(a.k) || !aligned16(a.v)) return false;
    for (int i = 1; i < 4; ++i)
        if (a.q_nb[i] % 16 || a.k_nb[i] % 16 || a.v_nb[i] % 16) return false;
    return a.q_nb[0] == 4 && a.k_nb[0] == 4 && a.v_nb[0] == 4;
}

void flash_mma(const AttnArgs& a, int batch, Precision operand, cudaStream_t s) {
    const dim3 grid(unsigned((a.Lq + kTileQ - 1) / kTileQ), unsigned(a.H), unsigned(batch));
    if (operand == Precision::F16) k_flash_mma<__half, 64><<<grid, kThreads, 0, s>>>(a);
    else k_flash_mma<__nv_bfloat16, 64><<<grid, kThreads, 0, s>>>(a);
    DD_CUDA_LAUNCHED();
}

} // namespace dd::cuda
