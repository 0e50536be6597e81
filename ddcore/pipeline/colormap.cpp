#include "tensor/fp_strict.h"

#include "pipeline/colormap.h"

#include <algorithm>
#include <cmath>

#include "pipeline/percentile.h"

namespace dd {

namespace {

// np.linspace(0, 1, num): i·(1/(num − 1)), the last entry exactly 1.
double linspace01(int i, int num) { return i == num - 1 ? 1.0 : double(i) * (1.0 / double(num - 1)); }

std::array<std::array<double, 3>, 256> build_spectral() {
    // ColorBrewer Spectral, 11 classes (matplotlib _cm._Spectral_data), as 8-bit values / 255.
    static const int anchors[11][3] = {{158, 1, 66},    {213, 62, 79},   {244, 109, 67},  {253, 174, 97},
                                       {254, 224, 139}, {255, 255, 191}, {230, 245, 152}, {171, 221, 164},
                                       {102, 194, 165}, {50, 136, 189},  {94, 79, 162}};
    constexpr int N = 256, K = 11;
    // matplotlib colors._create_lookup_table: anchors at x_k = (N − 1)·linspace(0, 1, K)[k], sample
    // points xind_i = (N − 1)·linspace(0, 1, N)[i]; ind = searchsorted(x, xind) (left) for the
    // interior points; lut = y[ind − 1] + (xind − x[ind − 1])/(x[ind] − x[ind − 1])·(y[ind] − y[ind − 1]).
    double x[K];
    for (int k = 0; k < K; ++k) x[k] = linspace01(k, K) * (N - 1);
    std::array<std::array<double, 3>, N> lut{};
    for (int c = 0; c < 3; ++c) {
        double y[K];
        for (int k = 0; k < K; ++k) y[k] = anchors[k][c] / 255.0;
        lut[0][c] = y[0];
        lut[N - 1][c] = y[K - 1];
        for (int i = 1; i < N - 1; ++i) {
            const double xi = (N - 1) * linspace01(i, N);
            const int ind = int(std::lower_bound(x, x + K, xi) - x);
            const double distance = (xi - x[ind - 1]) / (x[ind] - x[ind - 1]);
            lut[i][c] = std::clamp(distance * (y[ind] - y[ind - 1]) + y[ind - 1], 0.0, 1.0);
        }
    }
    return lut;
}

} // namespace

const std::array<std::array<double, 3>, 256>& spectral_lut() {
    static const std::array<std::array<double, 3>, 256> lut = build_spectral();
    return lut;
}

std::array<uint8_t, 3> spectral_rgb8(float x) {
    if (std::isnan(x)) return {0, 0, 0};
    float xa = x * 256.0f;  // matplotlib: xa *= N in the array's dtype (float32 here)
    if (xa == 256.0f) xa = 255.0f;
    int idx = xa < 0 ? 0 : xa >= 256.0f ? 255 : int(xa);
    const auto& c = spectral_lut()[size_t(idx)];
    return {uint8_t(c[0] * 255.0), uint8_t(c[1] * 255.0), uint8_t(c[2] * 255.0)};
}

std::vector<uint8_t> depth_vis_rgb(const float* depth, size_t n) {
    std::vector<float> v(depth, depth + n), inv;
    for (size_t i = 0; i < n; ++i)
        if (v[i] > 0) {
            v[i] = 1.0f / v[i];
            inv.push_back(v[i]);
        }
    double lo = 0, hi = 0;
    if (inv.size() > 10) {
        lo = percentile_linear(inv, 2);
        hi = percentile_linear(inv, 98);
    }
    if (lo == hi) lo -= 1e-6, hi += 1e-6;
    // numpy 1.x value-based casting: float32 array op float64 scalar stays float32, so both
    // the offset lo and the range hi − lo (a float64 scalar difference) are rounded to float32.
    const float lo32 = float(lo), range32 = float(hi - lo);
    std::vector<uint8_t> rgb(n * 3);
    for (size_t i = 0; i < n; ++i) {
        float t = (v[i] - lo32) / range32;
        t = std::isnan(t) ? t : std::min(std::max(t, 0.0f), 1.0f);
        const std::array<uint8_t, 3> c = spectral_rgb8(1.0f - t);
        rgb[3 * i] = c[0], rgb[3 * i + 1] = c[1], rgb[3 * i + 2] = c[2];
    }
    return rgb;
}

std::vector<uint8_t> pix_scale_vis_rgb(const float* s, size_t n, float max_ratio) {
    static const float grey[3] = {128, 128, 128}, blue[3] = {33, 102, 172}, red[3] = {178, 24, 43};
    const double denom = std::log(double(max_ratio > 1 ? max_ratio : 2.0f));
    std::vector<uint8_t> rgb(n * 3, 0);
    for (size_t i = 0; i < n; ++i) {
        if (!(s[i] > 0) || !std::isfinite(s[i])) continue;
        const double l = std::clamp(std::log(double(s[i])) / denom, -1.0, 1.0);
        const float* to = l < 0 ? blue : red;
        const double w = std::fabs(l);
        for (int c = 0; c < 3; ++c) rgb[3 * i + c] = uint8_t(std::lround(grey[c] + w * (to[c] - grey[c])));
    }
    return rgb;
}

} // namespace dd
