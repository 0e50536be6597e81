// Flash attention, F32 on the CUDA cores (the F32 precision, and head sizes the tensor-core
// kernel of attention_mma.cu does not take): softmax(q kᵀ·scale) v with an online softmax over
// key tiles held in shared memory, so no Lq x Lk matrix ever exists.
//   A block of 128 threads owns 128/G queries of one (head, batch); G lanes share a query, each
//   holding DL of its dims (q and the output accumulator in registers), and combine partial
//   dot products with warp shuffles. Head dims up to 128 (12, 64, 96 ...) pick G and DL.
//   Grouped form: the keys of query batch b are the concatenation over g < n_groups of kv
//   batch groups[b·n_groups + g]; tile rows are resolved through that table, never gathered.
#include <cmath>

#include "attention.cuh"
#include "ops.cuh"

namespace dd::cuda {
namespace {

constexpr int kThreads = 128, kTileK = 32;

template <int G, int DL>
__global__ void __launch_bounds__(kThreads) k_flash(AttnArgs a) {
    constexpr int QT = kThreads / G, DMAX = G * DL;
    constexpr int CH = DL + 4;  // per-lane chunk pitch: lanes of one query read distinct banks
    constexpr int ROW = G * CH;
    __shared__ __align__(16) float sK[kTileK * ROW];
    __shared__ __align__(16) float sV[kTileK * ROW];
    __shared__ const char* sKrow[kTileK];
    __shared__ const char* sVrow[kTileK];

    const int tid = threadIdx.x, g = tid % G, h = blockIdx.y, b = blockIdx.z;
    const int64_t qi = int64_t(blockIdx.x) * QT + tid / G;
    const bool active = qi < a.Lq;

    float q[DL], acc[DL];
    const float* qrow = reinterpret_cast<const float*>(a.q + b * a.q_nb[3] + h * a.q_nb[1] + (active ? qi : 0) * a.q_nb[2]);
#pragma unroll
    for (int i = 0; i < DL; ++i) {
        const int d = g * DL + i;
        q[i] = active && d < a.D ? qrow[d] : 0.0f;
        acc[i] = 0.0f;
    }
    float m = -INFINITY, l = 0.0f;
    const int64_t total = int64_t(a.Lk) * a.ng;

    for (int64_t t0 = 0; t0 < total; t0 += kTileK) {
        __syncthreads();  // the previous tile is consumed
        stage_kv_rows(a, b, h, t0, kTileK, sKrow, sVrow);
        __syncthreads();
        for (int e = tid; e < kTileK * DMAX; e += kThreads) {
            const int r = e / DMAX, d = e % DMAX;
            const char* kr = sKrow[r];
            float kv = 0.0f, vv = 0.0f;  // zero padding: never NaN garbage in the dot products
            if (kr && d < a.D) {
                kv = reinterpret_cast<const float*>(kr)[d];
                vv = reinterpret_cast<const float*>(sVrow[r])[d];
            }
            const int at = r * ROW + (d / DL) * CH + d % DL;
            sK[at] = kv;
            sV[at] = vv;
        }
        __syncthreads();

        const int64_t left = total - t0;
        const int nk = left < kTileK ? int(left) : kTileK;
        float s[kTileK];
        float mt = m;
#pragma unroll
        for (int j = 0; j < kTileK; ++j) {
            const float4* kr = reinterpret_cast<const float4*>(sK + j * ROW + g * CH);
            float dot = 0.0f;
#pragma unroll
            for (int i = 0; i < DL / 4; ++i) {
                const float4 kv = kr[i];
                dot += q[4 * i] * kv.x + q[4 * i + 1] * kv.y + q[4 * i + 2] * kv.z + q[4 * i + 3] * kv.w;
            }
#pragma unroll
            for (int off = 1; off < G; off <<= 1) dot += __shfl_xor_sync(0xffffffffu, dot, off);
            s[j] = j < nk ? dot * a.scale : -INFINITY;
            mt = fmaxf(mt, s[j]);
        }
        const float corr = expf(m - mt);  // 0 on the first tile (m = -inf)
        l *= corr;
#pragma unroll
        for (int i = 0; i < DL; ++i) acc[i] *= corr;
#pragma unroll
        for (int j = 0; j < kTileK; ++j) {
            const float p = expf(s[j] - mt);
            l += p;
            const float4* vr = reinterpret_cast<const float4*>(sV + j * ROW + g * CH);
#pragma unroll
            for (int i = 0; i < DL / 4; ++i) {
                const float4 vv = vr[i];
                acc[4 * i] += p * vv.x;
                acc[4 * i + 1] += p * vv.y;
                acc[4 * i + 2] += p * vv.z;
                acc[4 * i + 3] += p * vv.w;
            }
        }
        m = mt;
    }
    if (!active) return;
    float* o = a.out + ((int64_t(b) * a.Lq + qi) * a.H + h) * a.D;
    const float inv = 1.0f / l;
#pragma unroll
    for (int i = 0; i < DL; ++i) {
        const int d = g * DL + i;
        if (d < a.D) o[d] = acc[i] * inv;
    }
}

template <int G, int DL>
void launch(const AttnArgs& a, int batch, cudaStream_t s) {
    constexpr int QT = kThreads / G;
    const dim3 grid(unsigned((a.Lq + QT - 1) / QT), unsigned(a.H), unsigned(batch));
    k_flash<G, DL><<<grid, kThreads, 0, s>>>(a);
    DD_CUDA_LAUNCHED();
}

} // namespace

size_t prepare_attention(const Tensor* t, std::vector<unsigned char>& blob) {
    if (!t->table) return 0;
    return blob_append(blob, t->table, size_t(t->src[0]->ne[3] * t->ip[0]) * sizeof(int32_t));
}

void run_attention(Ctx& c, const Tensor* t) {
    const Tensor* q = t->src[0];
    const Tensor* k = t->src[1];
    const Tensor* v = t->src[2];
    if (q->ne[0] > 128)
        fail_as(ErrorKind::Backend, "CUDA attention: head size %lld of '%s' is over the supported 128",
                (long long)q->ne[0], q->name.c_str());
    if (q->ne[1] > 65535 || q->ne[3] > 65535)
        fail_as(ErrorKind::Backend, "CUDA attention: %lld heads x %lld batches of '%s' exceed the grid limit",
                (long long)q->ne[1], (long long)q->ne[3], q->name.c_str());
    if (q->ne[2] > INT32_MAX || k->ne[2] * t->ip[0] > INT32_MAX)
        fail_as(ErrorKind::Backend, "CUDA attention: %lld queries / %lld keys of '%s' exceed the 32-bit token index",
                (long long)q->ne[2], (long long)(k->ne[2] * t->ip[0]), q->name.c_str());
    AttnArgs a;
    a.q = c.ptr(q);
    a.k = c.ptr(k);
    a.v = c.ptr(v);
    for (int i = 0; i < 4; ++i) {
        a.q_nb[i] = int64_t(q->nb[i]);
        a.k_nb[i] = int64_t(k->nb[i]);
        a.v_nb[i] = int64_t(v->nb[i]);
    }
    a.D = int(q->ne[0]);
    a.H = int(q->ne[1]);
    a.Lq = int(q->ne[2]);
    a.Lk = int(k->ne[2]);
    a.ng = t->ip[0];
    a.groups = t->table ? static_cast<const int32_t*>(c.table(t)) : nullptr;
    a.scale = t->fp[0];
    a.out = c.f32(t);
    const int batch = int(q->ne[3]);
    if (c.precision != Precision::F32 && flash_mma_supported(a)) return flash_mma(a, int(k->ne[3]), batch, c.precision, c.stream);
    if (a.D <= 16) launch<1, 16>(a, batch, c.stream);
    else if (a.D <= 32) launch<1, 32>(a, batch, c.stream);
    else if (a.D <= 64) launch<2, 32>(a, batch, c.stream);
    else if (a.D <= 96) launch<2, 48>(a, batch, c.stream);
    else launch<4, 32>(a, batch, c.stream);
}

} // namespace dd::cuda
