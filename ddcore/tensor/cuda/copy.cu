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
// The coordinates stay in registers: indexing a local array by the run-time dim put it in
// local memory (a 176-byte stack frame per thread).
template <class I>
__global__ void k_concat(DevT a, DevT b, int dim, int64_t split, DevT y) {  // split = a.ne[dim]
    const I n = I(y.ne[0] * y.ne[1] * y.ne[2] * y.ne[3]);
    for (I i = blockIdx.x * I(blockDim.x) + threadIdx.x; i < n; i += I(gridDim.x) * blockDim.x) {
        int64_t i0, i1, i2, i3;
        unravel(i, y.ne, i0, i1, i2, i3);
        const int64_t along = dim == 0 ? i0 : dim == 1 ? i1 : dim == 2 ? i2 : i3;
        const bool from_a = along < split;
        // Field by field: binding a reference to a or b would take a parameter's address.
        const int64_t back = from_a ? 0 : split;  // b's coordinate along dim starts at 0
        const int64_t off = (i0 - (dim == 0 ? back : 0)) * (from_a ? a.nb[0] : b.nb[0]) +
                            (i1 - (dim == 1 ? back : 0)) * (from_a ? a.nb[1] : b.nb[1]) +
                            (i2 - (dim == 2 ? back : 0)) * (from_a ? a.nb[2] : b.nb[2]) +
                            (i3 - (dim == 3 ? back : 0)) * (from_a ? a.nb[3] : b.nb[3]);
        reinterpret_cast<float*>(y.p)[i] = *reinterpret_cast<const float*>((from_a ? a.p : b.p) + off);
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
    const int64_t split = t->src[0]->ne[dim];
    if (fits_u32(t->nelements()))
        k_concat<uint32_t><<<grid_of(t->nelements()), 256, 0, c.stream>>>(c.dev(t->src[0]), c.dev(t->src[1]), dim, split, c.dev(t));
    else
        k_concat<int64_t><<<grid_of(t->nelements()), 256, 0, c.stream>>>(c.dev(t->src[0]), c.dev(t->src[1]), dim, split, c.dev(t));
    DD_CUDA_LAUNCHED();
}

} // namespace dd::cuda
