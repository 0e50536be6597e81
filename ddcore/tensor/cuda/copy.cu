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

// y = a ++ b along dimension dim; y's shape is a's with ne[dim] = a.ne[dim] + b.ne[dim].
template <class I>
__global__ void k_concat(DevT a, DevT b, int dim, DevT y) {
    const I n = I(y.ne[0] * y.ne[1] * y.ne[2] * y.ne[3]);
    for (I i = blockIdx.x * I(blockDim.x) + threadIdx.x; i < n; i += I(gridDim.x) * blockDim.x) {
        int64_t idx[4];
        unravel(i, y.ne, idx[0], idx[1], idx[2], idx[3]);
        const bool from_a = idx[dim] < a.ne[dim];
        if (!from_a) idx[dim] -= a.ne[dim];
        const DevT& s = from_a ? a : b;
        reinterpret_cast<float*>(y.p)[i] = dev_ld(s, idx[0], idx[1], idx[2], idx[3]);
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
    if (fits_u32(t->nelements()))
        k_concat<uint32_t><<<grid_of(t->nelements()), 256, 0, c.stream>>>(c.dev(t->src[0]), c.dev(t->src[1]), t->ip[0], c.dev(t));
    else
        k_concat<int64_t><<<grid_of(t->nelements()), 256, 0, c.stream>>>(c.dev(t->src[0]), c.dev(t->src[1]), t->ip[0], c.dev(t));
    DD_CUDA_LAUNCHED();
}

} // namespace dd::cuda
