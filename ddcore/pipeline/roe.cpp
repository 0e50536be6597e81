#include "pipeline/roe.h"

#include <algorithm>
#include <cmath>
#include <exception>

#include "pipeline/masked_resize.h"
#include "tensor/error.h"

namespace dd {

namespace {

constexpr float kEps = 1e-7f;   // MoGe align's clamp of the denominators
constexpr size_t kRefine = 64;  // near-best local minima re-evaluated term by term

// Sample after upstream's sign step (x, y ← x·sign(x), y·sign(x)).
struct Signed {
    float x, y;
};
Signed sign_step(float x, float y) {
    const float s = x > 0 ? 1.0f : x < 0 ? -1.0f : 0.0f;
    return {x * s, y * s};
}
float ratio(Signed s) { return s.y / std::max(s.x, kEps); }

// A ratio or kink with the slope weights of its term, sorted by key.
struct Kink {
    float key, wx, wy;
};

// Sorted keys plus prefix sums px[k], py[k] of wx, wy over the first k entries, Neumaier-
// compensated so long sums keep the objective's small differences.
struct SortedKinks {
    std::vector<float> key;
    std::vector<double> px, py;
};

// Sorts the three kink lists at once (one thread each; a 4 x 6 clip has 393 k samples per
// list), then builds each one's keys and prefix sums.
void sort_kinks(std::vector<Kink>* lists[3], SortedKinks out[3]) {
#pragma omp parallel for schedule(static, 1)
    for (int l = 0; l < 3; ++l)
        std::sort(lists[l]->begin(), lists[l]->end(), [](const Kink& a, const Kink& b) { return a.key < b.key; });
    for (int l = 0; l < 3; ++l) {
        const std::vector<Kink>& v = *lists[l];
        SortedKinks& s = out[l];
        s.key.resize(v.size());
        s.px.assign(v.size() + 1, 0.0), s.py.assign(v.size() + 1, 0.0);
        double sx = 0, cx = 0, sy = 0, cy = 0;
        auto add = [](double& sum, double& comp, double x) {
            const double t = sum + x;
            comp += std::fabs(sum) >= std::fabs(x) ? (sum - t) + x : (x - t) + sum;
            sum = t;
        };
        for (size_t k = 0; k < v.size(); ++k) {
            s.key[k] = v[k].key;
            add(sx, cx, v[k].wx), add(sy, cy, v[k].wy);
            s.px[k + 1] = sx + cx, s.py[k + 1] = sy + cy;
        }
    }
}

} // namespace

RoeFit truncated_l1_scale(const float* x_in, const float* y_in, const float* w_in, int64_t n, float trunc) {
    if (n <= 0) fail("ROE scale fit: no samples (n = %lld)", (long long)n);
    if (!(trunc > 0)) fail("ROE scale fit: truncation must be positive (got %g)", double(trunc));

    // Only samples with w·x > 0 enter f and its derivatives; the others add exactly 0.
    std::vector<float> x, y, w, wx, wy;
    for (int64_t i = 0; i < n; ++i) {
        const Signed s = sign_step(x_in[i], y_in[i]);
        const float sx = w_in[i] * s.x;
        if (!(sx > 0)) continue;
        if (!std::isfinite(s.x) || !std::isfinite(s.y) || !std::isfinite(w_in[i]))
            fail("ROE scale fit: sample %lld is not finite (pred %g, target %g, weight %g)", (long long)i,
                 double(x_in[i]), double(y_in[i]), double(w_in[i]));
        x.push_back(s.x), y.push_back(s.y), w.push_back(w_in[i]);
        wx.push_back(sx), wy.push_back(w_in[i] * s.y);
    }
    const size_t m = x.size();
    if (m > size_t(INT32_MAX)) fail("ROE scale fit: too many valid samples (%zu)", m);

    // Term i is min(trunc, |a·wx − wy|): linear on [B, C] around the ratio A, constant outside.
    std::vector<Kink> ka(m), kb(m), kc(m);
    double x_total = 0, y_total = 0;
    for (size_t k = 0; k < m; ++k) {
        ka[k] = {y[k] / std::max(x[k], kEps), wx[k], wy[k]};
        kb[k] = {(wy[k] - trunc) / std::max(wx[k], kEps), wx[k], wy[k]};
        kc[k] = {(wy[k] + trunc) / std::max(wx[k], kEps), wx[k], wy[k]};
        x_total += wx[k], y_total += std::fabs(wy[k]);
    }
    std::vector<Kink>* lists[3] = {&ka, &kb, &kc};
    SortedKinks sorted[3];
    sort_kinks(lists, sorted);
    const SortedKinks &A = sorted[0], &B = sorted[1], &C = sorted[2];

    // Walk the distinct ratios upwards; (b_lt, b_le, c_lt, c_le) count kinks < a and <= a.
    struct Minimum {
        float a;
        double f;
    };
    std::vector<Minimum> minima;
    size_t b_lt = 0, b_le = 0, c_lt = 0, c_le = 0;
    for (size_t g0 = 0; g0 < m;) {
        const float a = A.key[g0];
        size_t g1 = g0;
        while (g1 < m && A.key[g1] == a) ++g1;
        while (b_lt < m && B.key[b_lt] < a) ++b_lt;
        while (b_le < m && B.key[b_le] <= a) ++b_le;
        while (c_lt < m && C.key[c_lt] < a) ++c_lt;
        while (c_le < m && C.key[c_le] <= a) ++c_le;
        // Slope contribution of term i: wx·(2[A<a] − [B<a] − [C<a]), i.e. −wx on (B, A), +wx on (A, C).
        const double left = 2 * A.px[g0] - B.px[b_lt] - C.px[c_lt];
        const double right = 2 * A.px[g1] - B.px[b_le] - C.px[c_le];
        if (left < 0 && right >= 0) {
            // f(a): trunc for a <= B or a >= C; a·wx − wy for A <= a < C; wy − a·wx for B < a < A.
            const double ad = a;
            const double f = double(trunc) * double((m - b_lt) + c_le) + 2 * (ad * A.px[g1] - A.py[g1]) -
                             (ad * C.px[c_le] - C.py[c_le]) - (ad * B.px[b_lt] - B.py[b_lt]);
            minima.push_back({a, f});
        }
        g0 = g1;
    }

    // Upstream's objective, term by term in float32 (summed in double).
    auto objective = [&](float a) {
        double f = 0;
        for (size_t k = 0; k < m; ++k) {
            const float d = a * x[k] - y[k];
            f += std::min(std::fabs(d) * w[k], trunc);
        }
        return f;
    };

    RoeFit fit;
    fit.n_valid = int64_t(m);
    if (minima.empty()) {  // upstream: no extremum -> sample 0, whatever its mask
        fit.index = 0;
        fit.scale = ratio(sign_step(x_in[0], y_in[0]));
        fit.loss = float(objective(fit.scale));
        return fit;
    }

    // The prefix-sum f has rounding noise from cancellation; re-evaluate the best (at most
    // kRefine) term by term so exact ties are seen as ties.
    std::sort(minima.begin(), minima.end(), [](const Minimum& p, const Minimum& q) { return p.f < q.f; });
    // Bound on the prefix-sum f's rounding error: a few hundred ulps of the largest partial sums.
    double a_max = 0;
    for (const Minimum& q : minima) a_max = std::max(a_max, std::fabs(double(q.a)));
    const double tol = 256 * 2.220446e-16 * (a_max * x_total + y_total + double(trunc) * double(m));
    size_t n_refine = 1;
    while (n_refine < std::min(minima.size(), kRefine) && minima[n_refine].f <= minima[0].f + tol) ++n_refine;
    std::vector<float> values(n_refine);
    std::vector<double> exact(n_refine);
    for (size_t r = 0; r < n_refine; ++r) values[r] = minima[r].a, exact[r] = objective(minima[r].a);

    // Every sample whose ratio equals a local minimum is one (invalid ones included, as upstream);
    // exact ties go to the largest flat index.
    std::vector<int64_t> last(n_refine, -1);
    for (int64_t i = n - 1; i >= 0; --i) {
        const float a = ratio(sign_step(x_in[i], y_in[i]));
        for (size_t r = 0; r < n_refine; ++r)
            if (last[r] < 0 && values[r] == a) last[r] = i;
    }
    size_t best = 0;
    for (size_t r = 1; r < n_refine; ++r)
        if (exact[r] < exact[best] || (exact[r] == exact[best] && last[r] > last[best])) best = r;
    fit.index = last[best];
    fit.scale = values[best];
    fit.loss = float(exact[best]);
    return fit;
}

RoeSamples roe_downsample(const float* pred, const float* gt, const uint8_t* mask, int64_t n_views, int height,
                          int width, int res_h, int res_w) {
    if (n_views <= 0 || height <= 0 || width <= 0 || res_h <= 0 || res_w <= 0)
        fail("ROE: bad sizes (%lld views of %dx%d to %dx%d)", (long long)n_views, height, width, res_h, res_w);
    const size_t hw = size_t(height) * width, lr = size_t(res_h) * res_w;
    RoeSamples s;
    s.pred.resize(n_views * lr), s.gt.resize(n_views * lr), s.weight.resize(n_views * lr), s.src.resize(n_views * lr);
    // One view per thread; an exception (out of memory) is passed on after the loop.
    std::vector<std::exception_ptr> failed(static_cast<size_t>(n_views));
#pragma omp parallel for schedule(dynamic, 1)
    for (int64_t v = 0; v < n_views; ++v) {
        try {
            const MaskedResize r = masked_nearest_resize(mask + v * hw, height, width, res_h, res_w);
            r.gather(pred + v * hw, s.pred.data() + v * lr);
            r.gather(gt + v * hw, s.gt.data() + v * lr);
            for (size_t k = 0; k < lr; ++k) {
                s.weight[v * lr + k] = r.valid[k] ? 1.0f : 0.0f;
                s.src[v * lr + k] = r.src[k];
            }
        } catch (...) {
            failed[size_t(v)] = std::current_exception();
        }
    }
    for (const std::exception_ptr& e : failed)
        if (e) std::rethrow_exception(e);
    return s;
}

RoeFit roe_global_scale(const float* pred, const float* gt, const uint8_t* mask, int64_t n_views, int height,
                        int width, const RoeOptions& opt) {
    const RoeSamples s = roe_downsample(pred, gt, mask, n_views, height, width, opt.resolution, opt.resolution);
    const RoeFit fit = truncated_l1_scale(s.pred.data(), s.gt.data(), s.weight.data(), int64_t(s.pred.size()),
                                          opt.truncation);
    if (fit.n_valid == 0 && !opt.allow_empty)
        fail("ROE global scale: no usable LiDAR sample in the %lld views after masking (LiDAR > 0.2 m outside "
             "the sky, positive predicted depth) and the %dx%d resize; cannot fit the metric scale",
             (long long)n_views, opt.resolution, opt.resolution);
    return fit;
}

} // namespace dd
