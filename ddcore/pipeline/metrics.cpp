#include "tensor/fp_strict.h"

#include "pipeline/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "pipeline/numpy_sum.h"
#include "pipeline/percentile.h"
#include "tensor/error.h"

namespace dd {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// torch: float32 mean of a 0/1 mask = float32(count) / float32(n), then ×100 in Python (double).
double percent(int64_t count, int64_t n) { return double(float(count) / float(n)) * 100.0; }

// OpenCV borderInterpolate(i, n, BORDER_REFLECT_101).
int reflect101(int i, int n) {
    if (n == 1) return 0;
    while (i < 0 || i >= n) i = i < 0 ? -i : 2 * n - 2 - i;
    return i;
}

// numpy float32 mean of the selected values, as a Python float.
double masked_mean(const std::vector<float>& v, const std::vector<uint8_t>& take, bool want) {
    std::vector<float> sel;
    for (size_t i = 0; i < v.size(); ++i)
        if (bool(take[i]) == want) sel.push_back(v[i]);
    return sel.empty() ? kNaN : double(numpy_mean(sel.data(), sel.size()));
}

} // namespace

std::optional<DepthMetrics> depth_metrics(const float* pred, const float* gt, const uint8_t* sky, size_t n) {
    const float eps = 1e-6f, d1 = 1.25f, d05 = float(std::sqrt(1.25)), in02 = 0.2f;
    int64_t count = 0, c1 = 0, c05 = 0, c02 = 0;
    double abs_rel_sum = 0;
    for (size_t i = 0; i < n; ++i) {
        const float p = pred[i], g = gt[i];
        if (!(g > 0 && p > 0) || (sky && sky[i])) continue;
        ++count;
        const float diff = std::fabs(p - g);
        abs_rel_sum += double(diff / std::max(g, eps));
        const float r = std::max(p / std::max(g, eps), g / std::max(p, eps));
        c1 += r < d1;
        c05 += r < d05;
        c02 += diff < in02;
    }
    if (count == 0) return std::nullopt;
    DepthMetrics m;
    m.n_pixels = count;
    m.absrel = double(float(abs_rel_sum / double(count)));
    m.delta1 = percent(c1, count);
    m.delta05 = percent(c05, count);
    m.absin02 = percent(c02, count);
    return m;
}

std::vector<float> sobel_magnitude(const float* a, int width, int height) {
    if (width <= 0 || height <= 0) fail("Sobel: bad image size %dx%d", width, height);
    const size_t w = size_t(width);
    // Separable as OpenCV: row pass (difference / [1 2 1] smoothing), then column pass, in float64.
    std::vector<double> dx(w * height), sm(w * height);
    for (int y = 0; y < height; ++y) {
        const float* row = a + y * w;
        for (int x = 0; x < width; ++x) {
            const double l = row[reflect101(x - 1, width)], c = row[x], r = row[reflect101(x + 1, width)];
            dx[y * w + x] = r - l;
            sm[y * w + x] = c * 2 + (l + r);
        }
    }
    std::vector<float> out(w * height);
    for (int y = 0; y < height; ++y) {
        const size_t up = size_t(reflect101(y - 1, height)) * w, mid = size_t(y) * w, down = size_t(reflect101(y + 1, height)) * w;
        for (size_t x = 0; x < w; ++x) {
            const double gx = dx[mid + x] * 2 + (dx[up + x] + dx[down + x]);
            const double gy = sm[down + x] - sm[up + x];
            out[mid + x] = float(std::sqrt(gx * gx + gy * gy));
        }
    }
    return out;
}

double spearman_rho(const float* a, const float* b, size_t n) {
    if (n < 2) return kNaN;
    auto ranks = [n](const float* v) {
        std::vector<uint32_t> order(n);
        std::iota(order.begin(), order.end(), 0u);
        std::stable_sort(order.begin(), order.end(), [v](uint32_t i, uint32_t j) { return v[i] < v[j]; });
        std::vector<int64_t> rank(n);
        for (size_t k = 0; k < n; ++k) rank[order[k]] = int64_t(k) + 1;
        return rank;
    };
    if (n > size_t(UINT32_MAX)) fail("Spearman: too many values (%zu)", n);
    const std::vector<int64_t> ra = ranks(a), rb = ranks(b);
    // Σd² is an integer below 2^53 for any image size here, so it is exact in double whatever
    // the summation order (upstream: np.sum of a float64 array).
    double s = 0;
    for (size_t i = 0; i < n; ++i) {
        const double d = double(ra[i] - rb[i]);
        s += d * d;
    }
    const double nn = double(n);
    return 1.0 - 6.0 * s / (nn * (nn * nn - 1));
}

std::vector<float> gray_from_rgb01(const float* rgb, size_t n) {
    std::vector<float> gray(n);
    float mx = -std::numeric_limits<float>::infinity();
    for (size_t i = 0; i < n; ++i) {
        gray[i] = ((rgb[3 * i] + rgb[3 * i + 1]) + rgb[3 * i + 2]) / 3.0f;
        mx = std::max(mx, gray[i]);
    }
    if (mx <= 1.0f)
        for (float& g : gray) g *= 255.0f;
    return gray;
}

namespace {
const float kMean[3] = {0.485f, 0.456f, 0.406f}, kStd[3] = {0.229f, 0.224f, 0.225f};
float denorm(float x, int c) { return std::min(std::max(x * kStd[c] + kMean[c], 0.0f), 1.0f); }
} // namespace

std::vector<float> rgb01_from_normalized_chw(const float* chw, int width, int height) {
    const size_t hw = size_t(width) * size_t(height);
    std::vector<float> out(hw * 3);
    for (int c = 0; c < 3; ++c)
        for (size_t i = 0; i < hw; ++i) out[3 * i + c] = denorm(chw[c * hw + i], c);
    return out;
}

std::vector<float> rgb01_from_rgb8(const uint8_t* rgb, size_t n) {
    std::vector<float> out(n * 3);
    for (size_t i = 0; i < 3 * n; ++i) {
        const int c = int(i % 3);
        const float x = float(rgb[i]) / 255.0f;
        out[i] = denorm((x - kMean[c]) / kStd[c], c);
    }
    return out;
}

double edge_contrast_ratio(const std::vector<float>& a, const std::vector<float>& b, double q) {
    if (a.size() != b.size()) fail("edge contrast ratio: %zu vs %zu values", a.size(), b.size());
    if (a.empty()) return kNaN;
    std::vector<float> tmp = a;
    const float tau = float(percentile_linear(tmp, q));  // numpy 1.x: array >= float64 scalar in float32
    std::vector<uint8_t> edge(a.size());
    for (size_t i = 0; i < a.size(); ++i) edge[i] = a[i] >= tau;
    const double mean_edge = masked_mean(b, edge, true), mean_non = masked_mean(b, edge, false);
    return std::isnan(mean_non) ? kNaN : mean_edge / (mean_non + 1e-8);
}

GradientMetrics gradient_metrics(const float* pred, const float* gray, const uint8_t* sky, int width, int height,
                                 double edge_percentile) {
    const std::vector<float> gi_all = sobel_magnitude(gray, width, height);
    const std::vector<float> gd_all = sobel_magnitude(pred, width, height);
    std::vector<float> gi, gd;
    gi.reserve(gi_all.size()), gd.reserve(gd_all.size());
    for (size_t i = 0; i < gi_all.size(); ++i)
        if (!(sky && sky[i])) gi.push_back(gi_all[i]), gd.push_back(gd_all[i]);
    GradientMetrics g;
    if (gi.empty()) {
        g.spearman = g.edge_cr = g.rev_edge_cr = kNaN;
        return g;
    }
    g.spearman = spearman_rho(gi.data(), gd.data(), gi.size());
    g.edge_cr = edge_contrast_ratio(gi, gd, edge_percentile);
    g.rev_edge_cr = edge_contrast_ratio(gd, gi, edge_percentile);
    return g;
}

std::optional<ViewMetrics> view_metrics(const float* pred, const float* gt, const uint8_t* sky, const float* gray,
                                        int width, int height) {
    if (width <= 0 || height <= 0) fail("metrics: bad image size %dx%d", width, height);
    const std::optional<DepthMetrics> d = depth_metrics(pred, gt, sky, size_t(width) * size_t(height));
    if (!d) return std::nullopt;
    ViewMetrics m;
    m.depth = *d;
    if (gray) {
        m.has_gradient = true;
        m.gradient = gradient_metrics(pred, gray, sky, width, height);
    }
    return m;
}

} // namespace dd
