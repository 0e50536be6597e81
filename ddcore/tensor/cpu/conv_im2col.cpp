// Convolution of any stride through im2col: the GEMM's B panel (kc rows of k = (ci, ky, kx) by
// nc output pixels of the whole batch) is gathered from the image one panel at a time, so the
// buffer stays kc x nc however large the images are. Used for the 14x14 stride-14 patch
// embeds, the 3x3 stride-2 convolutions and wide 1x1s, where the many output channels amortise
// the gather.
#include <algorithm>
#include <cstring>

#include "conv_impl.h"

namespace dd::cpu::conv {

bool pointwise(const Conv2dShape& s) {
    return s.kh == 1 && s.kw == 1 && s.stride_h == 1 && s.stride_w == 1 && s.pad_h == 0 && s.pad_w == 0;
}

namespace {

// B for pixels [first, first + n) of the whole batch, in im2col order k = (ci, ky, kx).
class Im2colPanel : public gemm::PackedPanelB {
public:
    Im2colPanel(const Conv2dShape& s, const float* in, int64_t first, int64_t n, int nr,
                int64_t kc_max, float* buffer)
        : PackedPanelB(n, nr, kc_max, buffer, nullptr), s_(s), in_(in), first_(first) {}

protected:
    void pack_strip(int64_t j0, int64_t k0, int64_t kc, float* dst, float*) const override {
        const int64_t oh = s_.out_h(), ow = s_.out_w(), hw = s_.h * s_.w;
        if (pointwise(s_)) {
            // Pixels of one image: row k of the strip is a piece of channel plane k0 + k.
            const int64_t p = first_ + j0, img = p / hw, pix = p - img * hw;
            const int have = int(std::min<int64_t>({nr_, n_ - j0, hw - pix}));
            if (have == std::min<int64_t>(nr_, n_ - j0)) {
                const float* src = in_ + (img * s_.cin + k0) * hw + pix;
                for (int64_t k = 0; k < kc; ++k, dst += nr_, src += hw) {
                    std::memcpy(dst, src, size_t(have) * sizeof(float));
                    std::memset(dst + have, 0, size_t(nr_ - have) * sizeof(float));
                }
                return;
            }
        }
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
    int64_t run(int64_t j) const override { return pixels_ - (first_ + j) % pixels_; }

private:
    int64_t pixels_, cout_, first_ = 0;
};

} // namespace

void conv_im2col(const Conv2dShape& s, const float* in, const WeightOperand& wt,
                 const float* bias, float* out, const gemm::Kernel& kern, int nth, const Epilogue* epi) {
    const int64_t K = s.cin * s.kh * s.kw, pixels = s.out_h() * s.out_w();
    const int64_t total = s.batch * pixels;
    const int64_t nc = std::min(gemm::round_up(total, kern.nr), kern.nc);
    float* const panel = gemm::thread_buffer(gemm::Slot::PanelB, size_t(kern.kc) * size_t(nc));
    const gemm::Workspace ws = gemm::workspace(kern, nth);
    BatchColumns cols(pixels, s.cout);
    for (int64_t first = 0; first < total; first += nc) {
        const int64_t n = std::min(nc, total - first);
        Im2colPanel b(s, in, first, n, kern.nr, kern.kc, panel);
        cols.set_first(first);
        const gemm::PanelOutput o{out, pixels, &cols, bias, nullptr, epi};
        gemm::gemm_panel(kern, nth, wt.src, s.cout, K, b, n, o, ws);
    }
}


} // namespace dd::cpu::conv
