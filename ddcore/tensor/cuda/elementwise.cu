// Elementwise nodes over any strides: unary functions, affine, binary ops with b broadcast
// (size-1 dimensions), SwiGLU. One thread per output element of the packed result.
#include <algorithm>
#include <cmath>

#include "elementwise.cuh"
#include "ops.cuh"

namespace dd::cuda {
namespace {

template <class I>
__global__ void k_unary(DevT x, float* y, int op, float s, float b) {
    const I n = I(x.ne[0] * x.ne[1] * x.ne[2] * x.ne[3]);
    for (I i = blockIdx.x * I(blockDim.x) + threadIdx.x; i < n; i += I(gridDim.x) * blockDim.x) {
        int64_t i0, i1, i2, i3;
        unravel(i, x.ne, i0, i1, i2, i3);
        y[i] = apply_unary(op, dev_ld(x, i0, i1, i2, i3), s, b);
    }
}

template <class I>
__global__ void k_binary(DevT a, DevT b, float* y, int op) {
    const I n = I(a.ne[0] * a.ne[1] * a.ne[2] * a.ne[3]);
    for (I i = blockIdx.x * I(blockDim.x) + threadIdx.x; i < n; i += I(gridDim.x) * blockDim.x) {
        int64_t i0, i1, i2, i3;
        unravel(i, a.ne, i0, i1, i2, i3);
        const float u = dev_ld(a, i0, i1, i2, i3);
        const float v = dev_ld(b, b.ne[0] == 1 ? 0 : i0, b.ne[1] == 1 ? 0 : i1, b.ne[2] == 1 ? 0 : i2,
                               b.ne[3] == 1 ? 0 : i3);
        y[i] = apply_binary(op, u, v);
    }
}

// Packed fast paths (the common case): flat indices, no per-element 64-bit divisions.
__global__ void k_unary_packed(const float* x, float* y, int64_t n, int op, float s, float b) {
    for (int64_t i = blockIdx.x * int64_t(blockDim.x) + threadIdx.x; i < n; i += int64_t(gridDim.x) * blockDim.x)
        y[i] = apply_unary(op, x[i], s, b);
}

// b packed with the same shape (period 0) or a packed row of `period` values repeated over rows.
// I: the index type (32-bit where it fits: a 64-bit modulo costs dozens of instructions).
template <class I>
__global__ void k_binary_packed(const float* a, const float* b, float* y, I n, I period, int op) {
    for (I i = blockIdx.x * I(blockDim.x) + threadIdx.x; i < n; i += I(gridDim.x) * blockDim.x) {
        y[i] = apply_binary(op, a[i], b[period ? i % period : i]);
    }
}

// y (h, ...) = silu(x[:h]) · x[h:] along dimension 0, one warp per row of y (row_coords).
__global__ void k_swiglu(DevT x, int64_t h, uint32_t n1, uint32_t n2, uint32_t rows, float* y) {
    const uint32_t lane = threadIdx.x % 32, warps = gridDim.x * (blockDim.x / 32);
    for (uint32_t r = blockIdx.x * (blockDim.x / 32) + threadIdx.x / 32; r < rows; r += warps) {
        int64_t i1, i2, i3;
        row_coords(r, n1, n2, i1, i2, i3);
        const char* src = x.p + i1 * x.nb[1] + i2 * x.nb[2] + i3 * x.nb[3];
        float* dst = y + int64_t(r) * h;
        for (int64_t i = lane; i < h; i += 32) {
            const float g = *reinterpret_cast<const float*>(src + i * x.nb[0]);
            dst[i] = g * sigmoid(g) * *reinterpret_cast<const float*>(src + (i + h) * x.nb[0]);
        }
    }
}

unsigned grid_of(int64_t n) { return std::min<unsigned>(grid_for(n, 256), 65536u * 8); }

} // namespace

void run_unary(Ctx& c, const Tensor* t) {
    const int op = t->op == Op::Affine ? kAffine : t->ip[0];
    if (t->src[0]->is_contiguous()) {
        k_unary_packed<<<grid_of(t->nelements()), 256, 0, c.stream>>>(c.f32(t->src[0]), c.f32(t), t->nelements(), op,
                                                                        t->fp[0], t->fp[1]);
        DD_CUDA_LAUNCHED();
        return;
    }
    if (fits_u32(t->nelements()))
        k_unary<uint32_t><<<grid_of(t->nelements()), 256, 0, c.stream>>>(c.dev(t->src[0]), c.f32(t), op, t->fp[0], t->fp[1]);
    else
        k_unary<int64_t><<<grid_of(t->nelements()), 256, 0, c.stream>>>(c.dev(t->src[0]), c.f32(t), op, t->fp[0], t->fp[1]);
    DD_CUDA_LAUNCHED();
}

void run_binary(Ctx& c, const Tensor* t) {
    const Tensor* a = t->src[0];
    const Tensor* b = t->src[1];
    const bool same = b->ne[0] == a->ne[0] && b->ne[1] == a->ne[1] && b->ne[2] == a->ne[2] && b->ne[3] == a->ne[3];
    const bool row = b->ne[0] == a->ne[0] && b->ne[1] == 1 && b->ne[2] == 1 && b->ne[3] == 1;
    if (a->is_contiguous() && b->is_contiguous() && (same || row)) {
        const int64_t n = t->nelements(), period = same ? 0 : a->ne[0];
        if (fits_u32(n))
            k_binary_packed<uint32_t><<<grid_of(n), 256, 0, c.stream>>>(c.f32(a), c.f32(b), c.f32(t), uint32_t(n),
                                                                        uint32_t(period), t->ip[0]);
        else
            k_binary_packed<int64_t><<<grid_of(n), 256, 0, c.stream>>>(c.f32(a), c.f32(b), c.f32(t), n, period, t->ip[0]);
        DD_CUDA_LAUNCHED();
        return;
    }
    if (fits_u32(t->nelements()))
        k_binary<uint32_t><<<grid_of(t->nelements()), 256, 0, c.stream>>>(c.dev(a), c.dev(b), c.f32(t), t->ip[0]);
    else
        k_binary<int64_t><<<grid_of(t->nelements()), 256, 0, c.stream>>>(c.dev(a), c.dev(b), c.f32(t), t->ip[0]);
    DD_CUDA_LAUNCHED();
}

void run_swiglu(Ctx& c, const Tensor* t) {
    k_swiglu<<<row_grid(t, "swiglu"), kRowBlock, 0, c.stream>>>(c.dev(t->src[0]), t->ne[0], uint32_t(t->ne[1]),
                                                                uint32_t(t->ne[2]), uint32_t(t->nrows()), c.f32(t));
    DD_CUDA_LAUNCHED();
}

} // namespace dd::cuda
