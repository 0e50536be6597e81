// Stride-1 convolution with no im2col. Output pixel (y, x) of a window reads input
// (y + ky - pad_h, x + kx - pad_w); laid out with a fixed row stride, every column of B is the
// same set of offsets ci*plane + ky*stride + kx away from the column's first pixel, so the
// micro-kernel reads B in place through one offset table.
//   The interior of each image (windows whose reads stay inside it) is read where it lies;
//   columns that would wrap around a row edge are computed, dropped, and done by the border
//   windows instead. This saves copying the image, which matters when there are few output
//   channels per input value (e.g. 3x3 128 -> 32 at 280x504).
//   The border frame (top and bottom rows, left and right columns), and narrow images whole,
//   are read from zero-padded copies, which is where the padding comes from.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "conv_impl.h"

namespace dd::cpu::conv {
namespace {

// Floats of input a zero-padded copy may hold (it is shared by the threads, mostly L2/L3).
constexpr int64_t kCopyFloats = int64_t(1) << 19;
// In-place windows are cut into GEMM panels of about this many columns (rows * width).
constexpr int64_t kPanelColumns = 16384;
// Narrower images are copied whole: their border windows would be a large share of the
// strips, and the many small GEMM calls cost more than the copy saves.
constexpr int64_t kInPlaceMinWidth = 128;

// Output rows [oy0, oy0 + rows) x columns [ox0, ox0 + cols) of one image.
struct Window {
    int64_t image, oy0, rows, ox0, cols;
    bool copy;  // read from a zero-padded copy rather than in place
};

struct Geometry {
    const Conv2dShape& s;
    int64_t oh, ow, image_floats, input_floats;
    int64_t copy_stride(const Window& w) const { return w.cols + s.kw - 1; }
    int64_t stride(const Window& w) const { return w.copy ? copy_stride(w) : s.w; }
    int64_t plane(const Window& w) const { return w.copy ? (w.rows + s.kh - 1) * copy_stride(w) : s.h * s.w; }
    int64_t columns(const Window& w) const { return (w.rows - 1) * stride(w) + w.cols; }
    // Offset of the window's first read, from the start of the input (in-place windows).
    int64_t origin(const Window& w) const {
        return w.image * image_floats + (w.oy0 - s.pad_h) * s.w + (w.ox0 - s.pad_w);
    }
    size_t copy_floats(const Window& w, int nr) const {
        return size_t(s.cin * plane(w) + nr + s.kw + 16);  // slack: the last strip reads past
    }
};

// Splits rows [y0, y1) x cols [x0, x1) of an image into copied windows within the budget.
void add_copies(const Geometry& g, std::vector<Window>& out, int64_t image, int64_t y0,
                int64_t y1, int64_t x0, int64_t x1) {
    if (y1 <= y0 || x1 <= x0) return;
    const int64_t stride = x1 - x0 + g.s.kw - 1;
    const int64_t fit = std::max<int64_t>(1, kCopyFloats / (g.s.cin * stride) - (g.s.kh - 1));
    const int64_t bands = (y1 - y0 + fit - 1) / fit, rows = (y1 - y0 + bands - 1) / bands;
    for (int64_t y = y0; y < y1; y += rows)
        out.push_back({image, y, std::min(rows, y1 - y), x0, x1 - x0, true});
}

std::vector<Window> plan_windows(const Geometry& g, int nr) {
    const Conv2dShape& s = g.s;
    // Output rows/columns whose reads all fall inside the image.
    const int64_t ry0 = std::min(s.pad_h, g.oh), ry1 = std::clamp(s.h - s.kh + s.pad_h + 1, ry0, g.oh);
    const int64_t cx0 = std::min(s.pad_w, g.ow), cx1 = std::clamp(s.w - s.kw + s.pad_w + 1, cx0, g.ow);
    const int64_t koff_max = (s.cin - 1) * s.h * s.w + (s.kh - 1) * s.w + (s.kw - 1);
    const int64_t rows_per_panel = std::max<int64_t>(1, kPanelColumns / s.w);
    std::vector<Window> v;
    for (int64_t n = 0; n < s.batch; ++n) {
        if (ry1 <= ry0 || cx1 <= cx0 || s.w < kInPlaceMinWidth) {
            add_copies(g, v, n, 0, g.oh, 0, g.ow);
            continue;
        }
        add_copies(g, v, n, 0, ry0, 0, g.ow);
        add_copies(g, v, n, ry0, ry1, 0, cx0);
        add_copies(g, v, n, ry0, ry1, cx1, g.ow);
        for (int64_t y = ry0; y < ry1; y += rows_per_panel) {
            Window w{n, y, std::min(rows_per_panel, ry1 - y), cx0, cx1 - cx0, false};
            const int64_t end = w.oy0 + w.rows;
            // The last strip of a panel reads up to nr - 1 columns past it; at the very end of
            // the input that could leave the buffer, so the rows concerned are copied instead.
            auto safe = [&] {
                return g.origin(w) + gemm::round_up(g.columns(w), nr) - 1 + koff_max < g.input_floats;
            };
            while (w.rows > 0 && !safe()) --w.rows;
            if (w.rows > 0) v.push_back(w);
            add_copies(g, v, n, w.oy0 + w.rows, end, w.ox0, w.ox0 + w.cols);
        }
        add_copies(g, v, n, ry1, g.oh, 0, g.ow);
    }
    return v;
}

// B for one window: column j is output pixel (oy0 + j / stride, ox0 + j % stride).
class WindowPanel : public gemm::PanelB {
public:
    WindowPanel(const Geometry& g, const float* in, float* buffer) : g_(g), in_(in), buf_(buffer) {}

    // Called outside the parallel region: may allocate.
    void set(const Window& w) {
        w_ = w;
        base_ = w.copy ? buf_ : in_ + g_.origin(w);
        const int64_t stride = g_.stride(w), plane = g_.plane(w);
        if (stride != stride_ || plane != plane_) {
            stride_ = stride;
            plane_ = plane;
            offsets_.resize(size_t(g_.s.cin * g_.s.kh * g_.s.kw));
            size_t k = 0;
            for (int64_t ci = 0; ci < g_.s.cin; ++ci)
                for (int64_t ky = 0; ky < g_.s.kh; ++ky)
                    for (int64_t kx = 0; kx < g_.s.kw; ++kx) offsets_[k++] = ci * plane + ky * stride + kx;
        }
    }
    bool per_block() const override { return false; }
    void prepare(int64_t, int64_t, int tid, int nth) override {
        if (w_.copy) copy_channels(g_.s.cin * tid / nth, g_.s.cin * (tid + 1) / nth);
    }
    const float* strip(int64_t j0, int64_t k0, const int64_t** offsets) const override {
        *offsets = offsets_.data() + k0;
        return base_ + j0;
    }

private:
    // Input rows and columns of the window, zero outside the image.
    void copy_channels(int64_t c0, int64_t c1) const {
        const Conv2dShape& s = g_.s;
        const int64_t x0 = w_.ox0 - s.pad_w;                      // first input column
        const int64_t lo = std::clamp<int64_t>(-x0, 0, stride_);  // columns left of the image
        const int64_t hi = std::clamp<int64_t>(s.w - x0, lo, stride_);
        const float* image = in_ + w_.image * g_.image_floats;
        for (int64_t ci = c0; ci < c1; ++ci)
            for (int64_t r = 0; r < w_.rows + s.kh - 1; ++r) {
                float* dst = buf_ + ci * plane_ + r * stride_;
                const int64_t iy = w_.oy0 - s.pad_h + r;
                if (iy < 0 || iy >= s.h) {
                    std::memset(dst, 0, size_t(stride_) * sizeof(float));
                    continue;
                }
                std::memset(dst, 0, size_t(lo) * sizeof(float));
                std::memcpy(dst + lo, image + (ci * s.h + iy) * s.w + x0 + lo, size_t(hi - lo) * sizeof(float));
                std::memset(dst + hi, 0, size_t(stride_ - hi) * sizeof(float));
            }
    }

    const Geometry& g_;
    const float* in_;
    float* buf_;
    Window w_{};
    const float* base_ = nullptr;
    int64_t stride_ = -1, plane_ = -1;
    std::vector<int64_t> offsets_;
};

class WindowColumns : public gemm::ColumnMap {
public:
    WindowColumns(int64_t out_w) : out_w_(out_w) {}
    void set(const Window& w, int64_t stride) {
        w_ = w;
        stride_ = stride;
    }
    int64_t offset(int64_t j) const override {
        const int64_t r = j / stride_, x = j - r * stride_;
        return x < w_.cols ? (w_.oy0 + r) * out_w_ + w_.ox0 + x : -1;
    }
    int64_t run(int64_t j) const override {
        const int64_t x = j % stride_;
        if (x >= w_.cols) return 0;
        // Whole output rows with no dropped columns continue into the next row.
        return w_.cols == stride_ && w_.cols == out_w_ ? INT64_MAX - j : w_.cols - x;
    }

private:
    int64_t out_w_;
    Window w_{};
    int64_t stride_ = 1;
};

} // namespace

void conv_stride1(const Conv2dShape& s, const float* in, const WeightOperand& wt,
                  const float* bias, float* out, const gemm::Kernel& kern, int nth, const Epilogue* epi) {
    const int64_t image_floats = s.cin * s.h * s.w;
    const Geometry g{s, s.out_h(), s.out_w(), image_floats, s.batch * image_floats};
    const std::vector<Window> windows = plan_windows(g, kern.nr);
    size_t copy_floats = 0;
    for (const Window& w : windows)
        if (w.copy) copy_floats = std::max(copy_floats, g.copy_floats(w, kern.nr));

    float* const copy = gemm::thread_buffer(gemm::Slot::Copy, std::max<size_t>(copy_floats, 1));
    const gemm::Workspace ws = gemm::workspace(kern, nth);
    WindowPanel b(g, in, copy);
    WindowColumns cols(g.ow);
    const int64_t K = s.cin * s.kh * s.kw, out_image = s.cout * g.oh * g.ow;
    for (const Window& w : windows) {
        b.set(w);
        cols.set(w, g.stride(w));
        const gemm::PanelOutput o{out + w.image * out_image, g.oh * g.ow, &cols, bias, nullptr, epi};
        gemm::gemm_panel(kern, nth, wt.src, s.cout, K, b, g.columns(w), o, ws);
    }
}

} // namespace dd::cpu::conv
