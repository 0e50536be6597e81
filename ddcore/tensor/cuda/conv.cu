// Convolutions as cuBLAS GEMMs with C = output pixels x output channels (column-major), so each
// image's result lands straight in NCHW:
//   conv2d: im2col of a bounded chunk (whole images, or a pixel range of one), then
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

struct ConvGeom {
    int64_t cin, h, w, kh, kw, sh, sw, ph, pw, ow, K, P;
};

// col[img][k][p - p0] for images [0, imgs) of x and pixels [p0, p0 + pc). I: the index type,
// 32-bit whenever the chunk fits (always, under kScratchBudget): the per-element divisions are
// the kernel's cost, and a 64-bit one takes dozens of instructions.
template <class T, class I>
__global__ void k_im2col(const float* x, ConvGeom g64, I p0, I pc, I n, T* col) {
    const I cin = I(g64.cin), h = I(g64.h), w = I(g64.w), kh = I(g64.kh), kw = I(g64.kw), K = I(g64.K);
    const I ow = I(g64.ow), sh = I(g64.sh), sw = I(g64.sw), ph = I(g64.ph), pw = I(g64.pw);
    for (I i = blockIdx.x * I(blockDim.x) + threadIdx.x; i < n; i += I(gridDim.x) * blockDim.x) {
        const I p = i % pc, rest = i / pc, k = rest % K, img = rest / K;
        const I ci = k / (kh * kw), kk = k % (kh * kw), ky = kk / kw, kx = kk % kw;
        const I pp = p0 + p, oy = pp / ow, ox = pp % ow;
        // Unsigned: a coordinate left of or above the image wraps around to one past its edge.
        const I iy = oy * sh + ky - ph, ix = ox * sw + kx - pw;
        float v = 0.0f;
        if (iy < h && ix < w)
            v = x[(size_t(img) * cin + ci) * size_t(h) * w + size_t(iy) * w + ix];
        col[i] = cvt<T>(v);
    }
}

template <class T>
void launch_im2col(cudaStream_t s, const float* x, const ConvGeom& g, int64_t p0, int64_t pc, int64_t imgs, T* col) {
    const int64_t n = imgs * g.K * pc;
    const unsigned grid = std::min<unsigned>(grid_for(n, 256), 65536u * 8);
    if (fits_u32(n + p0) && fits_u32(g.P)) k_im2col<T, uint32_t><<<grid, 256, 0, s>>>(x, g, uint32_t(p0), uint32_t(pc), uint32_t(n), col);
    else k_im2col<T, uint64_t><<<grid, 256, 0, s>>>(x, g, uint64_t(p0), uint64_t(pc), uint64_t(n), col);
}

void im2col(cudaStream_t s, GemmType t, const float* x, const ConvGeom& g, int64_t p0, int64_t pc, int64_t imgs,
            void* col) {
    switch (t) {
    case GemmType::F32: launch_im2col(s, x, g, p0, pc, imgs, static_cast<float*>(col)); break;
    case GemmType::BF16: launch_im2col(s, x, g, p0, pc, imgs, static_cast<__nv_bfloat16*>(col)); break;
    case GemmType::F16: launch_im2col(s, x, g, p0, pc, imgs, static_cast<__half*>(col)); break;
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

void run_conv2d(Ctx& c, const Tensor* t) {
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

    if (pointwise && gt == GemmType::F32) {  // the image already is the column matrix
        gemm(c, gt, false, false, int(g.P), int(cout), int(g.K), in, int(g.P), g.K * g.P, W, int(g.K), 0, out,
             int(g.P), cout * g.P, int(imgs));
    } else if (per_image <= kScratchBudget) {  // whole images per GEMM
        const int64_t chunk = std::clamp<int64_t>(int64_t(kScratchBudget / per_image), 1, imgs);
        Scratch col(c.stream, per_image * size_t(chunk));
        for (int64_t n0 = 0; n0 < imgs; n0 += chunk) {
            const int64_t nb = std::min(chunk, imgs - n0);
            const float* xs = in + n0 * g.cin * g.h * g.w;
            if (pointwise) convert_rows(c.stream, xs, g.K * g.P, nb, g.K * g.P, gt, col.as<void>());
            else im2col(c.stream, gt, xs, g, 0, g.P, nb, col.as<void>());
            gemm(c, gt, false, false, int(g.P), int(cout), int(g.K), col.as<void>(), int(g.P), g.K * g.P, W,
                 int(g.K), 0, out + n0 * cout * g.P, int(g.P), cout * g.P, int(nb));
        }
    } else {  // large images: pixel ranges of one image at a time
        const int64_t pc = std::max<int64_t>(256, int64_t(kScratchBudget / (size_t(g.K) * eb)) / 256 * 256);
        Scratch col(c.stream, size_t(g.K * std::min(pc, g.P)) * eb);
        for (int64_t n = 0; n < imgs; ++n)
            for (int64_t p0 = 0; p0 < g.P; p0 += pc) {
                const int64_t np = std::min(pc, g.P - p0);
                im2col(c.stream, gt, in + n * g.cin * g.h * g.w, g, p0, np, 1, col.as<void>());
                gemm(c, gt, false, false, int(np), int(cout), int(g.K), col.as<void>(), int(np), 0, W, int(g.K), 0,
                     out + n * cout * g.P + p0, int(g.P), 0, 1);
            }
    }
    if (b) add_bias(c.stream, out, c.f32(b), imgs, cout, g.P);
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
