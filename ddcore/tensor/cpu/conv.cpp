// Convolutions as GEMMs on the blocked driver, with C = output channels x output pixels so
// results land straight in NCHW and the bias is a per-row start value.
//   Stride 1 (3x3, 1x1, ...): bands of output rows. Each band's input rows are copied once,
//     zero-padded, into a buffer whose padded width every output row shares; the micro-kernel
//     then reads B in place at offset ci*plane + ky*width + kx from the strip's first pixel,
//     so there is no im2col at all. Columns that fall in the padding are computed and dropped.
//   Any other stride (14x14 patch embeds, 3x3 stride 2): im2col of one kc x nc panel at a
//     time, over the pixels of the whole batch; never a full im2col of an image.
//   Transposed k x k, stride k: one matmul over pixels, then a scatter into the k x k blocks.
#include <omp.h>

#include <algorithm>
#include <cstring>
#include <vector>

#include "../error.h"
#include "gemm.h"
#include "kernels.h"

namespace dd::cpu {
namespace {

// Weights are packed once per call when they fit this many floats, else block by block.
constexpr size_t kPrepackLimit = size_t(16) << 20;
// Floats per band buffer to aim for (the band is shared by all threads, mostly in L2/L3).
constexpr int64_t kBandFloats = int64_t(1) << 19;

void check_conv(const Conv2dShape& s, const float* in, const void* w, DType wtype, float* out) {
    if (s.batch < 0 || s.cin < 1 || s.h < 1 || s.w < 1 || s.cout < 1 || s.kh < 1 || s.kw < 1)
        fail("conv2d: expected batch >= 0 and positive cin, h, w, cout, kh, kw (got batch %lld, "
             "cin %lld, %lldx%lld, cout %lld, kernel %lldx%lld)",
             (long long)s.batch, (long long)s.cin, (long long)s.h, (long long)s.w,
             (long long)s.cout, (long long)s.kh, (long long)s.kw);
    if (s.stride_h < 1 || s.stride_w < 1 || s.pad_h < 0 || s.pad_w < 0)
        fail("conv2d: expected stride >= 1 and padding >= 0 (got stride %lldx%lld, pad %lldx%lld)",
             (long long)s.stride_h, (long long)s.stride_w, (long long)s.pad_h, (long long)s.pad_w);
    if (s.h + 2 * s.pad_h < s.kh || s.w + 2 * s.pad_w < s.kw)
        fail("conv2d: kernel %lldx%lld is larger than the padded input %lldx%lld",
             (long long)s.kh, (long long)s.kw, (long long)(s.h + 2 * s.pad_h),
             (long long)(s.w + 2 * s.pad_w));
    gemm::check_weight_type("conv2d", wtype, s.cin * s.kh * s.kw);
    if (s.batch > 0 && (!in || !w || !out)) fail("conv2d: in, w and out must be non-null");
}

// The weights as the A operand, packed up front when small enough.
struct WeightOperand {
    gemm::ASource src;
    gemm::AlignedBuffer packed;
    WeightOperand(const gemm::Kernel& kern, int nth, const void* w, DType type, int64_t rows,
                  int64_t k) {
        src.rows = {w, dtype_row_bytes(type, k), type};
        const size_t n = gemm::prepacked_size(kern, rows, k);
        if (n <= kPrepackLimit) {
            gemm::prepack_a(kern, nth, src.rows, rows, k, packed.get(n));
            src.packed = packed.data();
        }
    }
};

// ---- stride 1: bands read in place ---------------------------------------------------------

struct BandLayout {
    int64_t cin, h, w, kh, kw, pad_h, pad_w, out_h, out_w;
    int64_t width;        // padded row width, shared by input and (virtual) output rows
    int64_t band_rows;    // output rows per band
    int64_t plane;        // floats per channel in the band buffer
    size_t buffer_floats; // plane * cin plus slack read by the last strip's dropped columns
};

BandLayout band_layout(const Conv2dShape& s, int nr) {
    BandLayout g{s.cin, s.h, s.w, s.kh, s.kw, s.pad_h, s.pad_w, s.out_h(), s.out_w(), 0, 0, 0, 0};
    g.width = s.w + 2 * s.pad_w;
    const int64_t rows_fit = kBandFloats / std::max<int64_t>(1, s.cin * g.width) - (s.kh - 1);
    const int64_t bands = (g.out_h + std::clamp<int64_t>(rows_fit, 1, g.out_h) - 1) /
                          std::clamp<int64_t>(rows_fit, 1, g.out_h);
    g.band_rows = (g.out_h + bands - 1) / bands;  // even bands
    g.plane = (g.band_rows + s.kh - 1) * g.width;
    g.buffer_floats = size_t(g.plane * s.cin + nr + s.kw + 16);
    return g;
}

// B for one band: column j is output pixel (oy0 + j / width, j % width); columns with
// j % width >= out_w are padding and dropped by BandColumns.
class BandPanel : public gemm::PanelB {
public:
    BandPanel(const BandLayout& g, const int64_t* offsets, float* buffer)
        : g_(g), offsets_(offsets), buf_(buffer) {}
    void set_band(const float* image, int64_t oy0, int64_t rows) {
        image_ = image;
        oy0_ = oy0;
        rows_ = rows;
    }
    void prepare(int64_t k0, int64_t, int tid, int nth) override {
        if (tid == 0) k0_ = k0;
        if (k0 != 0) return;  // the whole band was copied for the first k block
        const int64_t c0 = g_.cin * tid / nth, c1 = g_.cin * (tid + 1) / nth;
        const int64_t in_rows = rows_ + g_.kh - 1;
        for (int64_t ci = c0; ci < c1; ++ci) {
            for (int64_t r = 0; r < in_rows; ++r) {
                float* dst = buf_ + ci * g_.plane + r * g_.width;
                const int64_t iy = oy0_ + r - g_.pad_h;
                if (iy < 0 || iy >= g_.h) {
                    std::memset(dst, 0, size_t(g_.width) * sizeof(float));
                    continue;
                }
                std::memset(dst, 0, size_t(g_.pad_w) * sizeof(float));
                std::memcpy(dst + g_.pad_w, image_ + (ci * g_.h + iy) * g_.w, size_t(g_.w) * sizeof(float));
                std::memset(dst + g_.pad_w + g_.w, 0, size_t(g_.pad_w) * sizeof(float));
            }
        }
    }
    const float* strip(int64_t j0, const int64_t** offsets) const override {
        *offsets = offsets_ + k0_;
        return buf_ + j0;
    }

private:
    const BandLayout& g_;
    const int64_t* offsets_;
    float* buf_;
    const float* image_ = nullptr;
    int64_t oy0_ = 0, rows_ = 0, k0_ = 0;
};

class BandColumns : public gemm::ColumnMap {
public:
    BandColumns(const BandLayout& g) : g_(g) {}
    void set_band(int64_t oy0) { oy0_ = oy0; }
    int64_t offset(int64_t j) const override {
        const int64_t r = j / g_.width, x = j - r * g_.width;
        return x < g_.out_w ? (oy0_ + r) * g_.out_w + x : -1;
    }

private:
    const BandLayout& g_;
    int64_t oy0_ = 0;
};

void conv_stride1(const Conv2dShape& s, const float* in, const WeightOperand& wt,
                  const float* bias, float* out, const gemm::Kernel& kern, int nth) {
    const BandLayout g = band_layout(s, kern.nr);
    const int64_t K = s.cin * s.kh * s.kw;
    std::vector<int64_t> offsets(static_cast<size_t>(K));
    for (int64_t ci = 0, k = 0; ci < s.cin; ++ci)
        for (int64_t ky = 0; ky < s.kh; ++ky)
            for (int64_t kx = 0; kx < s.kw; ++kx) offsets[size_t(k++)] = ci * g.plane + ky * g.width + kx;

    gemm::AlignedBuffer band;
    band.get(g.buffer_floats);
    gemm::Workspace ws;
    ws.reserve(kern, nth);
    BandPanel b(g, offsets.data(), band.data());
    BandColumns cols(g);
    const int64_t out_image = s.cout * g.out_h * g.out_w;
    for (int64_t n = 0; n < s.batch; ++n) {
        for (int64_t oy0 = 0; oy0 < g.out_h; oy0 += g.band_rows) {
            const int64_t rows = std::min(g.band_rows, g.out_h - oy0);
            b.set_band(in + n * s.cin * s.h * s.w, oy0, rows);
            cols.set_band(oy0);
            const gemm::PanelOutput o{out + n * out_image, g.out_h * g.out_w, &cols, bias, nullptr};
            // The last row's padding columns are not needed, so the panel stops at out_w.
            const int64_t cols_used = (rows - 1) * g.width + g.out_w;
            gemm::gemm_panel(kern, nth, wt.src, s.cout, K, b, cols_used, o, ws);
        }
    }
}

// ---- any stride: im2col panels ---------------------------------------------------------------

// B for pixels [first, first + n) of the whole batch, in im2col order k = (ci, ky, kx).
class Im2colPanel : public gemm::PackedPanelB {
public:
    Im2colPanel(const Conv2dShape& s, const float* in, int64_t first, int64_t n, int nr,
                int64_t kc_max, float* buffer)
        : PackedPanelB(n, nr, kc_max, buffer, nullptr), s_(s), in_(in), first_(first) {}

protected:
    void pack_strip(int64_t j0, int64_t k0, int64_t kc, float* dst, float*) const override {
        const int64_t oh = s_.out_h(), ow = s_.out_w(), hw = s_.h * s_.w;
        const float* base[64];
        int64_t iy0[64], ix0[64];
        const int have = int(std::min<int64_t>(nr_, n_ - j0));
        for (int j = 0; j < have; ++j) {
            const int64_t p = first_ + j0 + j, img = p / (oh * ow), pix = p - img * oh * ow;
            base[j] = in_ + img * s_.cin * hw;
            iy0[j] = (pix / ow) * s_.stride_h - s_.pad_h;
            ix0[j] = (pix % ow) * s_.stride_w - s_.pad_w;
        }
        int64_t ci = k0 / (s_.kh * s_.kw), ky = (k0 / s_.kw) % s_.kh, kx = k0 % s_.kw;
        for (int64_t k = 0; k < kc; ++k, dst += nr_) {
            for (int j = 0; j < have; ++j) {
                const int64_t iy = iy0[j] + ky, ix = ix0[j] + kx;
                const bool inside = iy >= 0 && iy < s_.h && ix >= 0 && ix < s_.w;
                dst[j] = inside ? base[j][ci * hw + iy * s_.w + ix] : 0.0f;
            }
            for (int j = have; j < nr_; ++j) dst[j] = 0.0f;
            if (++kx == s_.kw) {
                kx = 0;
                if (++ky == s_.kh) ky = 0, ++ci;
            }
        }
    }

private:
    const Conv2dShape& s_;
    const float* in_;
    int64_t first_;
};

// Pixel p of the batch (from the panel's first) -> its place in NCHW, rows being channels.
class BatchColumns : public gemm::ColumnMap {
public:
    BatchColumns(int64_t pixels, int64_t cout) : pixels_(pixels), cout_(cout) {}
    void set_first(int64_t first) { first_ = first; }
    int64_t offset(int64_t j) const override {
        const int64_t p = first_ + j, img = p / pixels_;
        return img * cout_ * pixels_ + (p - img * pixels_);
    }

private:
    int64_t pixels_, cout_, first_ = 0;
};

void conv_im2col(const Conv2dShape& s, const float* in, const WeightOperand& wt,
                 const float* bias, float* out, const gemm::Kernel& kern, int nth) {
    const int64_t K = s.cin * s.kh * s.kw, pixels = s.out_h() * s.out_w();
    const int64_t total = s.batch * pixels;
    const int64_t nc = std::min(gemm::round_up(total, kern.nr), kern.nc);
    gemm::AlignedBuffer panel;
    panel.get(size_t(kern.kc) * size_t(nc));
    gemm::Workspace ws;
    ws.reserve(kern, nth);
    BatchColumns cols(pixels, s.cout);
    for (int64_t first = 0; first < total; first += nc) {
        const int64_t n = std::min(nc, total - first);
        Im2colPanel b(s, in, first, n, kern.nr, kern.kc, panel.data());
        cols.set_first(first);
        const gemm::PanelOutput o{out, pixels, &cols, bias, nullptr};
        gemm::gemm_panel(kern, nth, wt.src, s.cout, K, b, n, o, ws);
    }
}

} // namespace

void conv2d(const Conv2dShape& s, const float* in, const void* w, DType wtype, const float* bias,
            float* out) {
    check_conv(s, in, w, wtype, out);
    if (s.batch == 0) return;
    const gemm::Kernel kern = gemm::active_kernel();
    const int nth = std::max(1, threads());
    const WeightOperand wt(kern, nth, w, wtype, s.cout, s.cin * s.kh * s.kw);
    if (s.stride_h == 1 && s.stride_w == 1)
        conv_stride1(s, in, wt, bias, out, kern, nth);
    else
        conv_im2col(s, in, wt, bias, out, kern, nth);
}

// ---- transposed convolution, kernel == stride -----------------------------------------------

void conv_transpose2d_kxk(int64_t batch, int64_t cin, int64_t h, int64_t w, int64_t cout,
                          int64_t k, const float* in, const void* wt, DType wtype,
                          const float* bias, float* out) {
    if (batch < 0 || cin < 1 || h < 1 || w < 1 || cout < 1 || k < 1)
        fail("conv_transpose2d: expected batch >= 0 and positive cin, h, w, cout, k (got batch "
             "%lld, cin %lld, %lldx%lld, cout %lld, k %lld)",
             (long long)batch, (long long)cin, (long long)h, (long long)w, (long long)cout,
             (long long)k);
    gemm::check_weight_type("conv_transpose2d", wtype, cin);
    if (batch == 0) return;
    if (!in || !wt || !out) fail("conv_transpose2d: in, wt and out must be non-null");

    // GEMM rows are pixels (x transposed to [pixel, cin]); columns are (co, a, b).
    const int64_t pixels = h * w, cols = cout * k * k;
    std::vector<float> col_bias;
    if (bias) {
        col_bias.resize(size_t(cols));
        for (int64_t c = 0; c < cols; ++c) col_bias[size_t(c)] = bias[c / (k * k)];
    }
    // Images per GEMM: enough rows to keep the kernel busy, a bounded temporary.
    const int64_t chunk = std::clamp<int64_t>((int64_t(16) << 20) / std::max<int64_t>(1, pixels * cols), 1, batch);
    std::vector<float> x(size_t(chunk * pixels * cin)), y(size_t(chunk * pixels * cols));
    const int nth = std::max(1, threads());
    const int64_t oh = h * k, ow = w * k;
    for (int64_t n0 = 0; n0 < batch; n0 += chunk) {
        const int64_t imgs = std::min(chunk, batch - n0);
        const float* src = in + n0 * cin * pixels;
#pragma omp parallel for collapse(2) schedule(static) num_threads(nth) if (nth > 1)
        for (int64_t i = 0; i < imgs; ++i)
            for (int64_t p0 = 0; p0 < pixels; p0 += 64)  // 64-pixel tiles keep both sides cached
                for (int64_t ci = 0; ci < cin; ++ci)
                    for (int64_t p = p0; p < std::min(pixels, p0 + 64); ++p)
                        x[size_t((i * pixels + p) * cin + ci)] = src[(i * cin + ci) * pixels + p];

        matmul(imgs * pixels, cols, cin, x.data(), cin, wt, wtype, bias ? col_bias.data() : nullptr,
               y.data(), cols);

        float* dst = out + n0 * cout * oh * ow;
#pragma omp parallel for collapse(2) schedule(static) num_threads(nth) if (nth > 1)
        for (int64_t i = 0; i < imgs; ++i)
            for (int64_t co = 0; co < cout; ++co)
                for (int64_t yy = 0; yy < h; ++yy)
                    for (int64_t a = 0; a < k; ++a) {
                        float* row = dst + ((i * cout + co) * oh + yy * k + a) * ow;
                        const float* from = y.data() + ((i * pixels + yy * w) * cols + (co * k + a) * k);
                        for (int64_t xx = 0; xx < w; ++xx)
                            for (int64_t b = 0; b < k; ++b) row[xx * k + b] = from[xx * cols + b];
                    }
    }
}

} // namespace dd::cpu
