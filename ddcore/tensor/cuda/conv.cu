// Convolutions as cuBLAS GEMMs with C = output pixels x output channels (column-major), so each
// image's result lands straight in NCHW:
//   conv2d: im2col of a bounded chunk (whole images, or a range of output rows of one), then
//     OUT_n (P x Cout) = COL (P x K) · W (K x Cout). 1x1 stride-1 convs use the image as COL.
//   conv-transpose, kernel == stride: Y_n (P x Cout·k·k) = X_n (P x Cin) · W, then a scatter
//     of each pixel's k x k block (no overlap, so no accumulation).
#include <cuda_bf16.h>
#include <cuda_fp16.h>

#include <algorithm>

#include "ops.cuh"

namespace dd::cuda {
namespace {

template <class T> __device__ __forceinline__ T cvt(float v);
template <> __device__ __forceinline__ float cvt<float>(float v) { return v; }
template <> __device__ __forceinline__ __half cvt<__half>(float v) { return __float2half_rn(v); }
template <> __device__ __forceinline__ __nv_bfloat16 cvt<__nv_bfloat16>(float v) { return __float2bfloat16_rn(v); }

constexpr int64_t kMaxGridYZ = 65535;

struct ConvGeom {
    int64_t cin, h, w, kh, kw, sh, sw, ph, pw, ow, K, P;
};

constexpr int kIm2colRows = 32;              // output rows per block
constexpr int kIm2colLanes = 32, kIm2colWarps = 8;

// col[img][k][p] for images [0, imgs) of x and the output rows [oy0, oy0 + rows), p counted
// from the chunk's first pixel (pc = rows · ow per (img, k) row of col). A block covers
// kIm2colRows output rows of one (img, k): the kernel tap and channel come from the block index,
// each warp takes every 8th of those rows and its lanes run along the row, so no thread divides
// and reads and writes are coalesced. (One block per row run of at most 128 pixels made a
// 3x3 256->256 conv at 144x80 over 4 images launch 1.5 M blocks of one element per thread,
// and the 4 x 6 clip's convolutions ran at 4 % of the tensor cores' peak: most likely bound by
// block scheduling, an inference not yet profiled.) Grid: x = row blocks, y = k - k0, z = img.
template <class T>
__global__ void __launch_bounds__(kIm2colLanes * kIm2colWarps)
    k_im2col(const float* x, ConvGeom g, int oy0, int rows, int64_t pc, int k0, T* col) {
    const int k = k0 + int(blockIdx.y), img = int(blockIdx.z);
    const int taps = int(g.kh * g.kw);
    const int ci = k / taps, kk = k - ci * taps, ky = kk / int(g.kw), kx = kk - ky * int(g.kw);
    const int ow = int(g.ow), w = int(g.w), sw = int(g.sw);
    const float* plane = x + (int64_t(img) * g.cin + ci) * g.h * g.w;
    T* dst = col + (int64_t(img) * g.K + k) * pc;
    const int r_end = min(rows, int(blockIdx.x + 1) * kIm2colRows);
    for (int r = int(blockIdx.x) * kIm2colRows + int(threadIdx.y); r < r_end; r += kIm2colWarps) {
        const int iy = (oy0 + r) * int(g.sh) + ky - int(g.ph);
        const bool row_in = unsigned(iy) < unsigned(g.h);
        const float* src = plane + int64_t(row_in ? iy : 0) * w;
        T* out = dst + int64_t(r) * ow;
        for (int ox = int(threadIdx.x); ox < ow; ox += kIm2colLanes) {
            const int ix = ox * sw + kx - int(g.pw);
            out[ox] = cvt<T>(row_in && unsigned(ix) < unsigned(w) ? src[ix] : 0.0f);
        }
    }
}

template <class T>
void launch_im2col(cudaStream_t s, const float* x, const ConvGeom& g, int64_t oy0, int64_t rows, int64_t imgs, T* col) {
    const dim3 block(kIm2colLanes, kIm2colWarps);
    for (int64_t k0 = 0; k0 < g.K; k0 += kMaxGridYZ) {  // grid y and z stop at 65535
        const dim3 grid(unsigned((rows + kIm2colRows - 1) / kIm2colRows), unsigned(std::min(kMaxGridYZ, g.K - k0)),
                        unsigned(imgs));
        k_im2col<T><<<grid, block, 0, s>>>(x, g, int(oy0), int(rows), rows * g.ow, int(k0), col);
    }
}

// k_im2col's 32-bit coordinates.
void check_im2col_limits(const ConvGeom& g, const char* name) {
    constexpr int64_t lim = int64_t(1) << 30;
    if (g.K >= lim || g.h * g.sh >= lim || g.w * g.sw >= lim)
        fail_as(ErrorKind::Backend,
                "CUDA conv2d '%s': %lld taps x input channels or a %lld x %lld input exceed the im2col kernel's 2^30",
                name, (long long)g.K, (long long)g.w, (long long)g.h);
}

void im2col(cudaStream_t s, GemmType t, const float* x, const ConvGeom& g, int64_t oy0, int64_t rows, int64_t imgs,
            void* col) {
    switch (t) {
    case GemmType::F32: launch_im2col(s, x, g, oy0, rows, imgs, static_cast<float*>(col)); break;
    case GemmType::BF16: launch_im2col(s, x, g, oy0, rows, imgs, static_cast<__nv_bfloat16*>(col)); break;
    case GemmType::F16: launch_im2col(s, x, g, oy0, rows, imgs, static_cast<__half*>(col)); break;
    }
    DD_CUDA_LAUNCHED();
}

// out (W·k, H·k, Cout, imgs) from Y [img][(co·k + a)·k + b][pixel] plus bias (I as above).
template <class I>
__global__ void k_scatter_kxk(const float* y, const float* bias, I w, I h, I cout, I k, I n, float* out) {
    const I ow = w * k, oh = h * k, P = w * h;
    for (I i = blockIdx.x * I(blockDim.x) + threadIdx.x; i < n; i += I(gridDim.x) * blockDim.x) {
        const I ox = i % ow, r1 = i / ow, oy = r1 % oh, r2 = r1 / oh, co = r2 % cout, img = r2 / cout;
        const I col = (co * k + oy % k) * k + ox % k;
        float v = y[(size_t(img) * cout * k * k + col) * P + (oy / k) * w + ox / k];
        if (bias) v += bias[co];
        out[i] = v;
    }
}

} // namespace

void run_conv2d(Ctx& c, const Tensor* t, const std::vector<Tensor*>* chain) {
    const Tensor* x = t->src[0];
    const Tensor* w = t->src[1];
    const Tensor* b = t->src[2];
    ConvGeom g;
    g.cin = x->ne[2];
    g.h = x->ne[1];
    g.w = x->ne[0];
    g.kh = w->ne[1];
    g.kw = w->ne[0];
    g.sh = t->ip[0];
    g.sw = t->ip[1];
    g.ph = t->ip[2];
    g.pw = t->ip[3];
    g.ow = t->ne[0];
    g.K = g.cin * g.kh * g.kw;
    g.P = t->ne[0] * t->ne[1];
    const int64_t cout = t->ne[2], imgs = t->ne[3];
    const GemmType gt = gemm_type(c.precision);
    const size_t eb = gemm_type_bytes(gt);
    const float* in = c.f32(x);
    float* out = c.f32(t);

    std::unique_ptr<Scratch> wkeep;
    const void* W = weight_operand(c, w, cout, g.K, gt, wkeep);
    const bool pointwise = g.kh == 1 && g.kw == 1 && g.sh == 1 && g.sw == 1 && g.ph == 0 && g.pw == 0;
    const size_t per_image = size_t(g.K * g.P) * eb;

    if (!(pointwise && gt == GemmType::F32)) check_im2col_limits(g, t->name.c_str());
    if (pointwise && gt == GemmType::F32) {  // the image already is the column matrix
        gemm(c, gt, false, false, int(g.P), int(cout), int(g.K), in, int(g.P), g.K * g.P, W, int(g.K), 0, out,
             int(g.P), cout * g.P, int(imgs));
    } else if (per_image <= kScratchBudget) {  // whole images per GEMM
        const int64_t chunk = std::clamp<int64_t>(int64_t(kScratchBudget / per_image), 1, std::min(imgs, kMaxGridYZ));
        Scratch col(c.stream, per_image * size_t(chunk));
        for (int64_t n0 = 0; n0 < imgs; n0 += chunk) {
            const int64_t nb = std::min(chunk, imgs - n0);
            const float* xs = in + n0 * g.cin * g.h * g.w;
            if (pointwise) convert_rows(c.stream, xs, g.K * g.P, nb, g.K * g.P, gt, col.as<void>());
            else im2col(c.stream, gt, xs, g, 0, t->ne[1], nb, col.as<void>());
            gemm(c, gt, false, false, int(g.P), int(cout), int(g.K), col.as<void>(), int(g.P), g.K * g.P, W,
                 int(g.K), 0, out + n0 * cout * g.P, int(g.P), cout * g.P, int(nb));
        }
    } else {  // large images: ranges of whole output rows of one image at a time
        const int64_t oh = t->ne[1];
        const int64_t rows = std::clamp<int64_t>(int64_t(kScratchBudget / (size_t(g.K * g.ow) * eb)), 1, oh);
        Scratch col(c.stream, size_t(g.K * rows * g.ow) * eb);
        for (int64_t n = 0; n < imgs; ++n)
            for (int64_t oy0 = 0; oy0 < oh; oy0 += rows) {
                const int64_t nr = std::min(rows, oh - oy0), np = nr * g.ow;
                im2col(c.stream, gt, in + n * g.cin * g.h * g.w, g, oy0, nr, 1, col.as<void>());
                gemm(c, gt, false, false, int(np), int(cout), int(g.K), col.as<void>(), int(np), 0, W, int(g.K), 0,
                     out + n * cout * g.P + oy0 * g.ow, int(g.P), 0, 1);
            }
    }
    run_epilogue(c, t, chain, b ? c.f32(b) : nullptr, cout, g.P);
}

void run_conv_transpose2d(Ctx& c, const Tensor* t) {
    const Tensor* x = t->src[0];
    const Tensor* w = t->src[1];
    const Tensor* b = t->src[2];
    const int64_t k = t->ip[0], cin = x->ne[2], h = x->ne[1], wd = x->ne[0], imgs = x->ne[3];
    const int64_t cout = t->ne[2], P = h * wd, cols = cout * k * k;
    const GemmType gt = gemm_type(c.precision);
    const size_t eb = gemm_type_bytes(gt);

    std::unique_ptr<Scratch> wkeep;
    const void* W = weight_operand(c, w, cols, cin, gt, wkeep);
    const size_t per_image = size_t(cols * P) * sizeof(float) + (gt == GemmType::F32 ? 0 : size_t(cin * P) * eb);
    const int64_t chunk = std::clamp<int64_t>(int64_t(kScratchBudget / per_image), 1, imgs);
    Scratch y(c.stream, size_t(cols * P * chunk) * sizeof(float));
    std::unique_ptr<Scratch> xs;
    if (gt != GemmType::F32) xs = std::make_unique<Scratch>(c.stream, size_t(cin * P * chunk) * eb);
    for (int64_t n0 = 0; n0 < imgs; n0 += chunk) {
        const int64_t nb = std::min(chunk, imgs - n0);
        const void* X = c.f32(x) + n0 * cin * P;
        if (xs) {
            convert_rows(c.stream, static_cast<const float*>(X), cin * P, nb, cin * P, gt, xs->as<void>());
            X = xs->as<void>();
        }
        gemm(c, gt, false, false, int(P), int(cols), int(cin), X, int(P), cin * P, W, int(cin), 0, y.as<float>(),
             int(P), cols * P, int(nb));
        const int64_t n_out = nb * cout * P * k * k;
        const unsigned grid = std::min<unsigned>(grid_for(n_out, 256), 65536u * 8);
        const float* bias = b ? c.f32(b) : nullptr;
        float* dst = c.f32(t) + n0 * cout * P * k * k;
        if (fits_u32(n_out))
            k_scatter_kxk<uint32_t><<<grid, 256, 0, c.stream>>>(y.as<float>(), bias, uint32_t(wd), uint32_t(h),
                                                               uint32_t(cout), uint32_t(k), uint32_t(n_out), dst);
        else
            k_scatter_kxk<uint64_t><<<grid, 256, 0, c.stream>>>(y.as<float>(), bias, wd, h, cout, k, n_out, dst);
        DD_CUDA_LAUNCHED();
    }
}

} // namespace dd::cuda
