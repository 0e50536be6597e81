#include "pipeline/masked_resize.h"

#include <algorithm>
#include <cstdint>

#include "tensor/error.h"

namespace dd {

namespace {

// One axis of the window geometry, exact. With f = src/dst, target t has centre (t + 0.5)·f and
// source cell c has centre c + 0.5, so the offset times 2·dst is the integer
// (2c + 1)·dst − (2t + 1)·src. Admissible offsets: −f/2 + ε < δ ≤ f/2 + ε.
struct Axis {
    int k = 0;                   // window size ceil(f)
    std::vector<int> origin;     // per target: first window cell, round_half_even(t·f)
    std::vector<int64_t> num;    // [t·k + a]: offset of cell origin + a, times 2·dst
    std::vector<uint8_t> ok;     // [t·k + a]: inside the source and within the window bounds
};

Axis make_axis(int src, int dst, double eps) {
    Axis ax;
    ax.k = (src + dst - 1) / dst;
    ax.origin.resize(dst);
    ax.num.resize(size_t(dst) * ax.k);
    ax.ok.resize(size_t(dst) * ax.k);
    const double e2 = eps * 2.0 * dst;  // ε in the units of num
    for (int t = 0; t < dst; ++t) {
        // round(t·src/dst), half to even like torch.round
        const int64_t p = int64_t(t) * src, q = p / dst, r2 = 2 * (p % dst);
        const int64_t o = r2 > dst ? q + 1 : r2 < dst ? q : q + (q & 1);
        ax.origin[t] = int(o);
        for (int a = 0; a < ax.k; ++a) {
            const int64_t c = o + a;
            const int64_t n = (2 * c + 1) * dst - (2 * int64_t(t) + 1) * src;
            ax.num[size_t(t) * ax.k + a] = n;
            ax.ok[size_t(t) * ax.k + a] = c >= 0 && c < src && double(n) > -src + e2 && double(n) <= src + e2;
        }
    }
    return ax;
}

struct Geometry {
    int src_h, src_w, dst_h, dst_w;
    Axis y, x;
    Geometry(int sh, int sw, int dh, int dw) : src_h(sh), src_w(sw), dst_h(dh), dst_w(dw) {
        if (sh <= 0 || sw <= 0 || dh <= 0 || dw <= 0)
            fail("masked nearest resize: sizes must be positive (source %dx%d, target %dx%d)", sh, sw, dh, dw);
        if (int64_t(sh) * sw > INT32_MAX)
            fail("masked nearest resize: source %dx%d has too many pixels", sh, sw);
        const double eps = 1.1920929e-7 * std::max(sh, sw);
        y = make_axis(sh, dh, eps);
        x = make_axis(sw, dw, eps);
    }
    // Squared distance scaled by (2·dst_w·2·dst_h)², exact: δx² + δy² ∝ (nx·dst_h)² + (ny·dst_w)².
    int64_t dist(int64_t ny, int64_t nx) const {
        const int64_t a = nx * dst_h, b = ny * dst_w;
        return a * a + b * b;
    }
};

} // namespace

void MaskedResize::gather(const float* img, float* out) const {
    const size_t n = src.size();
    for (size_t t = 0; t < n; ++t) out[t] = img[src[t]];
}

MaskedResize masked_nearest_resize(const uint8_t* mask, int src_h, int src_w, int dst_h, int dst_w) {
    const Geometry g(src_h, src_w, dst_h, dst_w);
    MaskedResize r;
    r.src_h = src_h, r.src_w = src_w, r.dst_h = dst_h, r.dst_w = dst_w;
    r.src.resize(size_t(dst_h) * dst_w);
    r.valid.resize(size_t(dst_h) * dst_w);
    const int kh = g.y.k, kw = g.x.k;
    for (int i = 0; i < dst_h; ++i) {
        const int oy = g.y.origin[i];
        for (int j = 0; j < dst_w; ++j) {
            const int ox = g.x.origin[j];
            int64_t best_d = INT64_MAX;
            int32_t best = -1;
            for (int a = 0; a < kh; ++a) {
                if (!g.y.ok[size_t(i) * kh + a]) continue;
                const int64_t ny = g.y.num[size_t(i) * kh + a];
                const int32_t row = (oy + a) * src_w;
                for (int b = 0; b < kw; ++b) {
                    if (!g.x.ok[size_t(j) * kw + b] || !mask[row + ox + b]) continue;
                    const int64_t d = g.dist(ny, g.x.num[size_t(j) * kw + b]);
                    if (d < best_d) best_d = d, best = row + ox + b;  // strict: first in window order wins
                }
            }
            const size_t t = size_t(i) * dst_w + j;
            r.valid[t] = best >= 0;
            // Fallback: the window's top-left cell, padding reads as pixel (0, 0).
            const bool inside = oy >= 0 && oy < src_h && ox >= 0 && ox < src_w;
            r.src[t] = best >= 0 ? best : inside ? oy * src_w + ox : 0;
        }
    }
    return r;
}

std::vector<int32_t> masked_nearest_ties(const uint8_t* mask, int src_h, int src_w, int dst_h, int dst_w,
                                         int row, int col) {
    const Geometry g(src_h, src_w, dst_h, dst_w);
    if (row < 0 || row >= dst_h || col < 0 || col >= dst_w)
        fail("masked nearest resize: target pixel (%d, %d) is outside %dx%d", row, col, dst_h, dst_w);
    const int kh = g.y.k, kw = g.x.k, oy = g.y.origin[row], ox = g.x.origin[col];
    std::vector<int32_t> ties;
    int64_t best_d = INT64_MAX;
    for (int a = 0; a < kh; ++a) {
        if (!g.y.ok[size_t(row) * kh + a]) continue;
        for (int b = 0; b < kw; ++b) {
            const int32_t s = (oy + a) * src_w + ox + b;
            if (!g.x.ok[size_t(col) * kw + b] || !mask[s]) continue;
            const int64_t d = g.dist(g.y.num[size_t(row) * kh + a], g.x.num[size_t(col) * kw + b]);
            if (d < best_d) best_d = d, ties.clear();
            if (d == best_d) ties.push_back(s);
        }
    }
    return ties;
}

} // namespace dd
