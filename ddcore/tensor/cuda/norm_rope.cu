// LayerNorm (one warp per row, statistics in double like the CPU reference) and 2-D RoPE
// (frequencies built on the host by the reference's own expression). Products and sums that
// the reference rounds separately are kept separate here (no FMA contraction).
#include <cmath>
#include <type_traits>

#include "ops.cuh"

namespace dd::cuda {
namespace {

constexpr int kRowsPerBlock = 8;  // warps per block, one row each

// One warp per row; lane l holds (or reads) the row's elements l, l + 32, ..., summed in that
// order, in double like the reference. VPL > 0: rows of up to 32·VPL values, read once into
// registers, every load in flight before the first sum (reading the row in each of the three
// passes, each waiting on the one before, was the old way and is still the VPL = 0 path for
// rows of any length).
template <int VPL>
__global__ void k_layer_norm(DevT x, const float* w, const float* b, float eps, int64_t rows, float* y) {
    const int64_t r = int64_t(blockIdx.x) * kRowsPerBlock + threadIdx.x / 32;
    const int lane = threadIdx.x % 32;
    if (r >= rows) return;
    const int64_t i1 = r % x.ne[1], i2 = (r / x.ne[1]) % x.ne[2], i3 = r / (x.ne[1] * x.ne[2]);
    const float* s = reinterpret_cast<const float*>(x.p + i1 * x.nb[1] + i2 * x.nb[2] + i3 * x.nb[3]);
    float* d = y + r * x.ne[0];
    const int64_t n = x.ne[0];
    using J = std::conditional_t<(VPL > 0), int, int64_t>;  // 32-bit indices where they fit: fewer registers
    const J per_lane = VPL > 0 ? J(VPL) : J((n + 31) / 32);
    float v[VPL > 0 ? VPL : 1];
    if constexpr (VPL > 0) {
#pragma unroll
        for (int j = 0; j < VPL; ++j) v[j] = lane + 32 * j < n ? s[lane + 32 * j] : 0.0f;
    }
    auto at = [&](J j) {
        if constexpr (VPL > 0) return v[j];
        else return s[lane + 32 * j];
    };
    double sum = 0;
#pragma unroll
    for (J j = 0; j < per_lane; ++j)
        if (lane + 32 * j < n) sum += at(j);
    for (int off = 16; off; off >>= 1) sum += __shfl_xor_sync(0xffffffffu, sum, off);
    const double mean = sum / double(n);
    double var = 0;
#pragma unroll
    for (J j = 0; j < per_lane; ++j)
        if (lane + 32 * j < n) {
            const double dv = double(at(j)) - mean;
            var += dv * dv;
        }
    for (int off = 16; off; off >>= 1) var += __shfl_xor_sync(0xffffffffu, var, off);
    var /= double(n);
    const float inv = float(1.0 / sqrt(var + double(eps)));
    const float mf = float(mean);
#pragma unroll
    for (J j = 0; j < per_lane; ++j) {
        const J i = lane + 32 * j;
        if (i >= n) break;
        float o = __fmul_rn(__fsub_rn(at(j), mf), inv);
        if (w) o = __fmul_rn(o, w[i]);
        if (b) o = __fadd_rn(o, b[i]);
        d[i] = o;
    }
}

// tables: q frequencies (padded to a multiple of 4 floats), then (y, x) int32 per token.
template <class I>  // index type: uint32_t when the tensor fits (cheaper divisions)
__global__ void k_rope2d(DevT x, const float* freq, const int32_t* pos, float* y) {
    const I D = I(x.ne[0]), half = D / 2, q = D / 4, n1 = I(x.ne[1]), n2 = I(x.ne[2]);
    const I n = I(x.ne[1] * x.ne[2] * x.ne[3]) * half;
    for (I i = blockIdx.x * I(blockDim.x) + threadIdx.x; i < n; i += I(gridDim.x) * blockDim.x) {
        const I jj = i % half, r = i / half, part = jj / q, j = jj % q;
        const int64_t i1 = r % n1, i2 = (r / n1) % n2, i3 = r / (n1 * n2);
        const float* s = reinterpret_cast<const float*>(x.p + i1 * x.nb[1] + i2 * x.nb[2] + i3 * x.nb[3]) + part * half;
        float* o = y + int64_t(r) * D + part * half;
        const float ang = __fmul_rn(float(pos[2 * i2 + part]), freq[j]);
        const float c = cosf(ang), sn = sinf(ang);
        const float a = s[j], b = s[j + q];
        o[j] = __fsub_rn(__fmul_rn(a, c), __fmul_rn(b, sn));
        o[j + q] = __fadd_rn(__fmul_rn(b, c), __fmul_rn(a, sn));
    }
}

} // namespace

void run_layer_norm(Ctx& c, const Tensor* t) {
    const Tensor* x = t->src[0];
    const int64_t rows = t->nrows(), n = x->ne[0];
    const unsigned grid = unsigned((rows + kRowsPerBlock - 1) / kRowsPerBlock);
    const float* w = t->src[1] ? c.f32(t->src[1]) : nullptr;
    const float* b = t->src[2] ? c.f32(t->src[2]) : nullptr;
    const DevT xd = c.dev(x);
    auto launch = [&](auto kernel) { kernel<<<grid, 32 * kRowsPerBlock, 0, c.stream>>>(xd, w, b, t->fp[0], rows, c.f32(t)); };
    // Registers per lane by row length: QK-norm rows of 64, ViT widths 1024 and 1536.
    if (n <= 64) launch(k_layer_norm<2>);
    else if (n <= 128) launch(k_layer_norm<4>);
    else if (n <= 256) launch(k_layer_norm<8>);
    else if (n <= 512) launch(k_layer_norm<16>);
    else if (n <= 1024) launch(k_layer_norm<32>);
    else if (n <= 1536) launch(k_layer_norm<48>);
    else launch(k_layer_norm<0>);
    DD_CUDA_LAUNCHED();
}

size_t prepare_rope(const Tensor* t, std::vector<unsigned char>& blob) {
    const int64_t D = t->ne[0], half = D / 2, q = D / 4;
    const float base = t->fp[0];
    std::vector<float> freq(size_t((q + 3) / 4 * 4), 0.0f);
    for (int64_t j = 0; j < q; ++j) freq[size_t(j)] = 1.0f / std::pow(base, float(2 * j) / float(half));
    const size_t off = blob_append(blob, freq.data(), freq.size() * sizeof(float));
    blob_append(blob, t->table, size_t(2 * t->ne[2]) * sizeof(int32_t));  // lands right after: 16-byte multiple
    return off;
}

void run_rope2d(Ctx& c, const Tensor* t) {
    const int64_t q = t->ne[0] / 4;
    const float* freq = static_cast<const float*>(c.table(t));
    const int32_t* pos = reinterpret_cast<const int32_t*>(freq + (q + 3) / 4 * 4);
    const int64_t n = t->nrows() * (t->ne[0] / 2);
    const unsigned grid = std::min<unsigned>(grid_for(n, 256), 65536u * 8);
    if (fits_u32(t->nelements())) k_rope2d<uint32_t><<<grid, 256, 0, c.stream>>>(c.dev(t->src[0]), freq, pos, c.f32(t));
    else k_rope2d<int64_t><<<grid, 256, 0, c.stream>>>(c.dev(t->src[0]), freq, pos, c.f32(t));
    DD_CUDA_LAUNCHED();
}

} // namespace dd::cuda
