// Layout nodes: strided -> packed copies (Cont, and Backend::read of views) and Concat.
#include <algorithm>

#include "ops.cuh"

namespace dd::cuda {
namespace {

template <class I>
__global__ void k_copy(DevT x, float* y) {
    const I n = I(x.ne[0] * x.ne[1] * x.ne[2] * x.ne[3]);
    for (I i = blockIdx.x * I(blockDim.x) + threadIdx.x; i < n; i += I(gridDim.x) * blockDim.x) {
        int64_t i0, i1, i2, i3;
        unravel(i, x.ne, i0, i1, i2, i3);
        y[i] = dev_ld(x, i0, i1, i2, i3);
    }
}

// y = a ++ b along dimension dim; y's shape is a's with ne[dim] = a.ne[dim] + b.ne[dim]. One
// warp per row (i1, i2, i3) of y: the row's coordinates and source come from one division
// chain per row, and its lanes copy along dim 0 (split into a's and b's parts when dim is 0).
// Splitting a flat index per element cost three divisions and four 64-bit products each.
__global__ void k_concat_rows(DevT a, DevT b, int dim, int64_t split, DevT y, uint32_t rows) {
    const uint32_t n1 = uint32_t(y.ne[1]), n2 = uint32_t(y.ne[2]), lane = threadIdx.x % 32;
    const int64_t n0 = y.ne[0];
    const uint32_t warps = gridDim.x * (blockDim.x / 32);
    for (uint32_t r = blockIdx.x * (blockDim.x / 32) + threadIdx.x / 32; r < rows; r += warps) {
        int64_t c1, c2, c3;
        row_coords(r, n1, n2, c1, c2, c3);
        float* dst = reinterpret_cast<float*>(y.p) + int64_t(r) * n0;
        if (dim == 0) {
            const char* pa = a.p + c1 * a.nb[1] + c2 * a.nb[2] + c3 * a.nb[3];
            const char* pb = b.p + c1 * b.nb[1] + c2 * b.nb[2] + c3 * b.nb[3];
            for (int64_t i = lane; i < n0; i += 32)
                dst[i] = i < split ? *reinterpret_cast<const float*>(pa + i * a.nb[0])
                                   : *reinterpret_cast<const float*>(pb + (i - split) * b.nb[0]);
            continue;
        }
        const int64_t along = dim == 1 ? c1 : dim == 2 ? c2 : c3;
        const bool from_a = along < split;
        const int64_t back = from_a ? 0 : split;  // b's coordinate along dim starts at 0
        // Field by field: binding a reference to a or b would take a parameter's address.
        const char* p = (from_a ? a.p : b.p) + (c1 - (dim == 1 ? back : 0)) * (from_a ? a.nb[1] : b.nb[1]) +
                        (c2 - (dim == 2 ? back : 0)) * (from_a ? a.nb[2] : b.nb[2]) +
                        (c3 - (dim == 3 ? back : 0)) * (from_a ? a.nb[3] : b.nb[3]);
        const int64_t nb0 = from_a ? a.nb[0] : b.nb[0];
        for (int64_t i = lane; i < n0; i += 32) dst[i] = *reinterpret_cast<const float*>(p + i * nb0);
    }
}

unsigned grid_of(int64_t n) { return std::min<unsigned>(grid_for(n, 256), 65536u * 8); }

} // namespace

void copy_strided(cudaStream_t s, const DevT& src, float* dst) {
    const int64_t n = src.ne[0] * src.ne[1] * src.ne[2] * src.ne[3];
    if (fits_u32(n)) k_copy<uint32_t><<<grid_of(n), 256, 0, s>>>(src, dst);
    else k_copy<int64_t><<<grid_of(n), 256, 0, s>>>(src, dst);
    DD_CUDA_LAUNCHED();
}

void run_cont(Ctx& c, const Tensor* t) { copy_strided(c.stream, c.dev(t->src[0]), c.f32(t)); }

void run_concat(Ctx& c, const Tensor* t) {
    const int dim = int(t->ip[0]);
    k_concat_rows<<<row_grid(t, "concat"), kRowBlock, 0, c.stream>>>(c.dev(t->src[0]), c.dev(t->src[1]), dim,
                                                                     t->src[0]->ne[dim], c.dev(t), uint32_t(t->nrows()));
    DD_CUDA_LAUNCHED();
}

} // namespace dd::cuda
