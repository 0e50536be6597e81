// Multi-resolution LiDAR prompt against drivingdepth-tiny's prompt.packed_sparse_depth.
// m0 is bit-exact, d0 and the other masks within 1e-6. Levels 1-3 are compared tie-tolerantly:
// upstream picks among equidistant nearest pixels by float32 rounding, so we show that some choice
// among the equidistant candidates of every low-res pixel reproduces the fixture after the
// bilinear upsampling.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "pipeline/lidar_prompt.h"
#include "pipeline/masked_resize.h"
#include "tensor/error.h"
#include "tensor/safetensors.h"
#include "test_util.h"

using namespace dd;

namespace {

// max |a − b| / max(1, |b|): the fixture's atol 1e-6 made scale-aware, because our per-frame mean
// is the correctly rounded one while PyTorch's vectorised sum is 1 ulp off on some frames, which
// moves normalised depths (up to ~5 here) by 1-2 ulp.
double max_diff(const float* a, const float* b, size_t n) {
    double m = 0;
    for (size_t i = 0; i < n; ++i)
        m = std::max(m, std::fabs(double(a[i]) - double(b[i])) / std::max(1.0, std::fabs(double(b[i]))));
    return m;
}

double sum_abs_diff(const std::vector<float>& a, const float* b) {
    double s = 0;
    for (size_t i = 0; i < a.size(); ++i) s += std::fabs(double(a[i]) - double(b[i]));
    return s;
}

struct TieResult {
    double max_err = 0;   // after the best choice among equidistant candidates
    int tied = 0;         // low-res pixels with several distinct candidate values
    int other_choice = 0; // of those, where the fixture needs another than the first
    int not_first = 0;    // pixels where the packer did not take the first nearest candidate
};

// Low-res level of one image: candidate values per pixel (ours first), then coordinate descent
// over the tied pixels until the upsampled map stops improving.
TieResult match_level(const float* d0, const uint8_t* mask, int H, int W, int lh, int lw, const float* ref) {
    const MaskedResize r = masked_nearest_resize(mask, H, W, lh, lw);
    std::vector<float> low(size_t(lh) * lw);
    r.gather(d0, low.data());
    std::vector<std::vector<float>> cand(low.size());
    TieResult res;
    for (int i = 0; i < lh; ++i)
        for (int j = 0; j < lw; ++j) {
            const size_t t = size_t(i) * lw + j;
            for (int32_t s : masked_nearest_ties(mask, H, W, lh, lw, i, j))
                if (std::find(cand[t].begin(), cand[t].end(), d0[s]) == cand[t].end()) cand[t].push_back(d0[s]);
            if (!cand[t].empty() && cand[t][0] != low[t]) ++res.not_first;
            if (cand[t].size() > 1) ++res.tied;
        }
    std::vector<float> up(size_t(H) * W);
    auto error = [&]() {
        bilinear_resize(low.data(), lh, lw, up.data(), H, W);
        return sum_abs_diff(up, ref);
    };
    double err = error();
    for (int sweep = 0; sweep < 8; ++sweep) {
        bool changed = false;
        for (size_t t = 0; t < low.size(); ++t) {
            if (cand[t].size() < 2) continue;
            const float keep = low[t];
            float best = keep;
            for (float c : cand[t]) {
                low[t] = c;
                const double e = error();
                if (e < err) err = e, best = c;
            }
            low[t] = best;
            changed |= best != keep;
        }
        if (!changed) break;
    }
    for (size_t t = 0; t < low.size(); ++t)
        if (cand[t].size() > 1 && low[t] != cand[t][0]) ++res.other_choice;
    bilinear_resize(low.data(), lh, lw, up.data(), H, W);
    res.max_err = max_diff(up.data(), ref, up.size());
    return res;
}

} // namespace

TEST_CASE("prompt: drivingdepth-tiny packed_sparse_depth (tie-tolerant, masks exact)") {
    auto in = SafetensorsFile::open(ddtest::data_dir() + "/drivingdepth-tiny/inputs.safetensors");
    auto ex = SafetensorsFile::open(ddtest::data_dir() + "/drivingdepth-tiny/expected.safetensors");
    const std::vector<float> sparse = in->to_floats("sparse_depth");  // (1, 12, 42, 70)
    const std::vector<float> ref = ex->to_floats("prompt.packed_sparse_depth");  // (1, 12, 8, 42, 70)
    const int T = 2, V = 6, S = T * V, H = 42, W = 70;
    const size_t hw = size_t(H) * W;
    REQUIRE(sparse.size() == S * hw);
    REQUIRE(ref.size() == S * 8 * hw);

    const std::vector<float> got = build_lidar_prompt(sparse.data(), T, V, H, W);
    REQUIRE(got.size() == ref.size());

    double d0_err = 0, m_err[4] = {0, 0, 0, 0}, d_err[4] = {0, 0, 0, 0};
    int tied = 0, other = 0, not_first = 0;
    for (int s = 0; s < S; ++s) {
        const float* g = got.data() + size_t(s) * 8 * hw;
        const float* e = ref.data() + size_t(s) * 8 * hw;
        d0_err = std::max(d0_err, max_diff(g, e, hw));
        for (int l = 0; l < 4; ++l) m_err[l] = std::max(m_err[l], max_diff(g + (4 + l) * hw, e + (4 + l) * hw, hw));
        std::vector<uint8_t> mask(hw);
        for (size_t k = 0; k < hw; ++k) mask[k] = sparse[s * hw + k] > 0;
        for (int l = 1; l < 4; ++l) {
            const TieResult r = match_level(g, mask.data(), H, W, H >> l, W >> l, e + l * hw);
            d_err[l] = std::max(d_err[l], r.max_err);
            tied += r.tied, other += r.other_choice, not_first += r.not_first;
        }
    }
    MESSAGE("max |err| / max(1, |ref|): d0 " << d0_err << "; masks m0..m3 " << m_err[0] << ", " << m_err[1] << ", "
                              << m_err[2] << ", " << m_err[3] << "; d1..d3 after tie matching " << d_err[1] << ", "
                              << d_err[2] << ", " << d_err[3] << "; " << tied << " tied low-res pixels, " << other
                              << " where the fixture took another equidistant candidate");
    CHECK(not_first == 0);
    CHECK(d0_err <= 1e-6);
    CHECK(m_err[0] == 0.0);  // the exact 0/1 mask
    for (int l = 1; l < 4; ++l) {
        CHECK(m_err[l] <= 1e-6);
        CHECK(d_err[l] <= 1e-6);
    }
}

TEST_CASE("prompt: per-frame normalisation and layout on constant LiDAR") {
    // Frame 0 all 2 m, frame 1 all 5 m: every depth channel is 1, every mask channel 1.
    const int T = 2, V = 3, H = 16, W = 24;
    const size_t hw = size_t(H) * W;
    std::vector<float> sp(T * V * hw);
    for (size_t k = 0; k < sp.size(); ++k) sp[k] = k < V * hw ? 2.0f : 5.0f;
    const std::vector<float> p = build_lidar_prompt(sp.data(), T, V, H, W);
    REQUIRE(p.size() == T * V * 8 * hw);
    double err = 0;
    for (float v : p) err = std::max(err, std::fabs(double(v) - 1.0));
    CHECK(err == 0.0);

    // One point per frame: d0 is 1 there and 0 elsewhere; m0 marks it.
    std::fill(sp.begin(), sp.end(), 0.0f);
    sp[5] = 7.0f;                          // frame 0, view 0
    sp[(V + 2) * hw + 3 * W + 9] = 3.0f;   // frame 1, view 2
    const std::vector<float> q = build_lidar_prompt(sp.data(), T, V, H, W);
    CHECK(q[5] == 1.0f);
    CHECK(q[4 * hw + 5] == 1.0f);
    CHECK(q[((V + 2) * 8) * hw + 3 * W + 9] == 1.0f);
    CHECK(q[((V + 2) * 8 + 4) * hw + 3 * W + 9] == 1.0f);
    CHECK(std::all_of(q.begin(), q.end(), [](float v) { return std::isfinite(v); }));
}

TEST_CASE("prompt: a frame without LiDAR and a too small image are errors") {
    const int T = 2, V = 2, H = 8, W = 8;
    std::vector<float> sp(T * V * H * W, 0.0f);
    sp[3] = 10.0f;  // frame 0 only
    CHECK_THROWS_WITH(build_lidar_prompt(sp.data(), T, V, H, W),
                      "LiDAR prompt: frame 1 has no LiDAR point in any of its 2 views, so its depths cannot be "
                      "normalised; give every frame some LiDAR returns or run without the prompt");
    std::vector<float> small(4 * 7, 1.0f);
    CHECK_THROWS_WITH(build_lidar_prompt(small.data(), 1, 1, 4, 7),
                      "LiDAR prompt: image 4x7 is too small for 4 levels (needs at least 8x8)");
}
