// Resize of (W, H, C, N) maps. The taps (source indices and weights per output column and row)
// are built on the host with the CPU reference's float arithmetic and uploaded with the other
// tables, so both backends sample identically; the kernel only blends, rounding each product
// and sum separately as the reference does.
#include <algorithm>
#include <cmath>

#include "ops.cuh"

namespace dd::cuda {
namespace {

struct Tap2 { int32_t i0, i1; float w1; };            // v[i0]·(1 − w1) + v[i1]·w1
struct Tap4 { int32_t i[4]; float w[4]; };

float cubic_near(float x, float A) { return ((A + 2) * x - (A + 3)) * x * x + 1; }      // |x| <= 1
float cubic_far(float x, float A) { return ((A * x - 5 * A) * x + 8 * A) * x - 4 * A; }  // 1 < |x| < 2

void bilinear_taps(int64_t in, int64_t out, bool align_corners, std::vector<Tap2>& taps) {
    const float scale = align_corners ? (out > 1 ? float(in - 1) / float(out - 1) : 0.0f) : float(in) / float(out);
    for (int64_t o = 0; o < out; ++o) {
        const float src = align_corners ? scale * float(o) : std::max(0.0f, scale * (float(o) + 0.5f) - 0.5f);
        const int64_t i0 = std::min(int64_t(src), in - 1);
        const int64_t i1 = std::min(i0 + 1, in - 1);
        taps.push_back({int32_t(i0), int32_t(i1), src - float(i0)});
    }
}

void bicubic_taps(int64_t in, int64_t out, float inv_scale, std::vector<Tap4>& taps) {
    const float A = -0.75f;
    for (int64_t o = 0; o < out; ++o) {
        const float src = inv_scale * (float(o) + 0.5f) - 0.5f;
        const int64_t f = int64_t(std::floor(src));
        const float t = src - float(f);
        Tap4 tp;
        tp.w[0] = cubic_far(t + 1.0f, A);
        tp.w[1] = cubic_near(t, A);
        tp.w[2] = cubic_near(1.0f - t, A);
        tp.w[3] = cubic_far(2.0f - t, A);
        for (int k = 0; k < 4; ++k) tp.i[k] = int32_t(std::clamp<int64_t>(f - 1 + k, 0, in - 1));
        taps.push_back(tp);
    }
}

__device__ __forceinline__ float mul(float a, float b) { return __fmul_rn(a, b); }
__device__ __forceinline__ float add(float a, float b) { return __fadd_rn(a, b); }

// Taps: ow columns then oh rows. A block is 32 lanes along output rows x 8 rows; each row
// (oy, plane) is split once, not each element (three 64-bit divisions per element before).
constexpr int kLanes = 32, kRows = 8;

__global__ void k_bilinear(const float* x, uint32_t iw, uint32_t ih, uint32_t ow, uint32_t oh, uint32_t rows,
                           const Tap2* taps, float* y) {
    for (uint32_t row = blockIdx.y * kRows + threadIdx.y; row < rows; row += gridDim.y * kRows) {
        const uint32_t oy = row % oh, p = row / oh;
        const Tap2 ty = taps[ow + oy];
        const float* r0 = x + (int64_t(p) * ih + ty.i0) * iw;
        const float* r1 = x + (int64_t(p) * ih + ty.i1) * iw;
        const float wy1 = ty.w1, wy0 = 1.0f - ty.w1;
        float* out = y + int64_t(row) * ow;
        for (uint32_t ox = blockIdx.x * kLanes + threadIdx.x; ox < ow; ox += gridDim.x * kLanes) {
            const Tap2 tx = taps[ox];
            const float wx1 = tx.w1, wx0 = 1.0f - tx.w1;
            const float a = add(mul(wx0, r0[tx.i0]), mul(wx1, r0[tx.i1]));
            const float b = add(mul(wx0, r1[tx.i0]), mul(wx1, r1[tx.i1]));
            out[ox] = add(mul(wy0, a), mul(wy1, b));
        }
    }
}

__global__ void k_bicubic(const float* x, uint32_t iw, uint32_t ih, uint32_t ow, uint32_t oh, uint32_t rows,
                          const Tap4* taps, float* y) {
    for (uint32_t row = blockIdx.y * kRows + threadIdx.y; row < rows; row += gridDim.y * kRows) {
        const uint32_t oy = row % oh, p = row / oh;
        const Tap4 ty = taps[ow + oy];
        float* out = y + int64_t(row) * ow;
        for (uint32_t ox = blockIdx.x * kLanes + threadIdx.x; ox < ow; ox += gridDim.x * kLanes) {
            const Tap4 tx = taps[ox];
            float acc = 0.0f;
            for (int k = 0; k < 4; ++k) {
                const float* r = x + (int64_t(p) * ih + ty.i[k]) * iw;
                float v = mul(r[tx.i[0]], tx.w[0]);
                v = add(v, mul(r[tx.i[1]], tx.w[1]));
                v = add(v, mul(r[tx.i[2]], tx.w[2]));
                v = add(v, mul(r[tx.i[3]], tx.w[3]));
                acc = k == 0 ? mul(v, ty.w[0]) : add(acc, mul(v, ty.w[k]));
            }
            out[ox] = acc;
        }
    }
}

} // namespace

size_t prepare_resize(const Tensor* t, std::vector<unsigned char>& blob) {
    const Tensor* x = t->src[0];
    const ResizeMode mode = ResizeMode(t->ip[0]);
    if (mode == ResizeMode::BicubicScale) {
        std::vector<Tap4> taps;
        bicubic_taps(x->ne[0], t->ne[0], t->fp[0], taps);
        bicubic_taps(x->ne[1], t->ne[1], t->fp[1], taps);
        return blob_append(blob, taps.data(), taps.size() * sizeof(Tap4));
    }
    if (mode != ResizeMode::Bilinear && mode != ResizeMode::BilinearAlignCorners)
        fail_as(ErrorKind::Internal, "internal error: unknown resize mode %d", t->ip[0]);
    std::vector<Tap2> taps;
    bilinear_taps(x->ne[0], t->ne[0], mode == ResizeMode::BilinearAlignCorners, taps);
    bilinear_taps(x->ne[1], t->ne[1], mode == ResizeMode::BilinearAlignCorners, taps);
    return blob_append(blob, taps.data(), taps.size() * sizeof(Tap2));
}

void run_resize(Ctx& c, const Tensor* t) {
    const Tensor* x = t->src[0];  // packed (W, H, C, N)
    const int64_t rows = t->ne[1] * t->ne[2] * t->ne[3];
    if (!fits_u32(rows) || !fits_u32(t->ne[0]) || !fits_u32(x->ne[0]) || !fits_u32(x->ne[1]))
        fail_as(ErrorKind::Backend, "CUDA resize '%s': %s exceeds the kernel's 32-bit rows and columns",
                t->name.c_str(), t->shape_str().c_str());
    const dim3 block(kLanes, kRows);
    const dim3 grid(unsigned(std::min<int64_t>((t->ne[0] + kLanes - 1) / kLanes, 64)),
                    unsigned(std::min<int64_t>((rows + kRows - 1) / kRows, 65535)));
    if (ResizeMode(t->ip[0]) == ResizeMode::BicubicScale)
        k_bicubic<<<grid, block, 0, c.stream>>>(c.f32(x), uint32_t(x->ne[0]), uint32_t(x->ne[1]), uint32_t(t->ne[0]),
                                                uint32_t(t->ne[1]), uint32_t(rows),
                                                static_cast<const Tap4*>(c.table(t)), c.f32(t));
    else
        k_bilinear<<<grid, block, 0, c.stream>>>(c.f32(x), uint32_t(x->ne[0]), uint32_t(x->ne[1]), uint32_t(t->ne[0]),
                                                 uint32_t(t->ne[1]), uint32_t(rows),
                                                 static_cast<const Tap2*>(c.table(t)), c.f32(t));
    DD_CUDA_LAUNCHED();
}

} // namespace dd::cuda
