// Nested post-processing against drivingdepth-tiny: from the fixture's own D_prior, S_pix,
// confidence, metric sky and raw LiDAR to nested.* and output.* (sky mask, ROE mask, s_g,
// depth, org_depth, sky fill, confidence).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <random>
#include <string>
#include <vector>

#include "model/hparams.h"
#include "pipeline/postprocess.h"
#include "pipeline/quantile.h"
#include "tensor/error.h"
#include "tensor/safetensors.h"
#include "test_util.h"

using namespace dd;

namespace {

double max_rel(const std::vector<float>& a, const std::vector<float>& b) {
    REQUIRE(a.size() == b.size());
    double m = 0;
    for (size_t i = 0; i < a.size(); ++i)
        m = std::max(m, std::fabs(double(a[i]) - double(b[i])) / std::max(1e-30, std::fabs(double(b[i]))));
    return m;
}

size_t count_diff(const std::vector<uint8_t>& a, const std::vector<float>& b) {
    REQUIRE(a.size() == b.size());
    size_t n = 0;
    for (size_t i = 0; i < a.size(); ++i) n += float(a[i]) != b[i];
    return n;
}

} // namespace

TEST_CASE("postprocess_options takes the model's sky and ROE settings") {
    PreprocParams pre;
    pre.sky_threshold = 0.45f;
    pre.sky_cap = 200.0f;
    pre.roe_lidar_min = 0.5f;
    pre.roe_resolution = 64;
    pre.roe_truncation = 0.8f;
    const PostprocessOptions po = postprocess_options(pre);
    CHECK(po.sky_threshold == 0.45f);
    CHECK(po.sky_cap == 200.0f);
    CHECK(po.lidar_min == 0.5f);
    CHECK(po.roe.resolution == 64);
    CHECK(po.roe.truncation == 0.8f);
    CHECK(po.sky_quantile == PostprocessOptions{}.sky_quantile);  // not a model setting
}

TEST_CASE("postprocess: drivingdepth-tiny nested.* and output.*") {
    auto in = SafetensorsFile::open(ddtest::data_dir() + "/drivingdepth-tiny/inputs.safetensors");
    auto ex = SafetensorsFile::open(ddtest::data_dir() + "/drivingdepth-tiny/expected.safetensors");
    const std::vector<float> prior = ex->to_floats("anyview.prior_depth"), pix = ex->to_floats("anyview.pix_scale");
    const std::vector<float> conf = ex->to_floats("anyview.prior_depth_conf"), sky = ex->to_floats("metric.sky");
    const std::vector<float> lidar = in->to_floats("sparse_depth");

    NestedInputs ni;
    ni.prior_depth = prior.data(), ni.pix_scale = pix.data(), ni.prior_conf = conf.data();
    ni.sky = sky.data(), ni.lidar = lidar.data();
    ni.n_images = 12, ni.height = 42, ni.width = 70;
    const NestedOutputs out = postprocess_nested(ni);

    const std::vector<float> non_sky = ex->to_floats("nested.non_sky_mask");
    std::vector<uint8_t> non_sky_got(out.sky_mask.size());
    for (size_t i = 0; i < non_sky_got.size(); ++i) non_sky_got[i] = !out.sky_mask[i];
    CHECK(count_diff(non_sky_got, non_sky) == 0);
    CHECK(count_diff(out.sky_mask, ex->to_floats("output.sky_mask")) == 0);
    CHECK(count_diff(out.align_mask, ex->to_floats("roe.align_mask")) == 0);

    const double e_dc = max_rel(out.depth_corrected, ex->to_floats("anyview.depth_corrected"));
    const float e_scale = ex->to_floats("output.scale_factor")[0];
    const float e_sky = ex->to_floats("nested.sky_max_depth")[0];
    const double e_depth = max_rel(out.depth, ex->to_floats("output.depth"));
    const double e_org = max_rel(out.org_depth, ex->to_floats("output.org_depth"));
    const double e_conf = max_rel(out.depth_conf, ex->to_floats("output.depth_conf"));
    MESSAGE(std::setprecision(9) << "s_g " << out.roe.scale << " (expected " << e_scale << ", index " << out.roe.index
                                 << "), sky depth " << out.sky_depth << " (expected " << e_sky << "); max rel err: D_c "
                                 << e_dc << ", depth " << e_depth << ", org_depth " << e_org << ", depth_conf " << e_conf);
    CHECK(e_dc <= 1e-6);
    // rtol 2e-4 after s_g admits the neighbouring ROE candidate (fixture README).
    CHECK(std::fabs(out.roe.scale - e_scale) <= 2e-4 * e_scale);
    CHECK(std::fabs(out.sky_depth - e_sky) <= 2e-4 * e_sky);
    CHECK(e_depth <= 2e-4);
    CHECK(e_org <= 2e-4);
    CHECK(e_conf == 0.0);
}

// torch.quantile's rule over a full sort: the reference for the radix selection.
static float sorted_quantile(std::vector<float> v, float q) {
    std::sort(v.begin(), v.end());
    const float rank = q * float(v.size() - 1);
    const size_t lo = std::min(size_t(rank), v.size() - 1), hi = std::min(size_t(std::ceil(rank)), v.size() - 1);
    const float below = v[lo], above = v[hi], t = rank - float(lo);
    return t < 0.5f ? below + t * (above - below) : above - (above - below) * (1.0f - t);
}

TEST_CASE("quantile_linear: radix selection equals a full sort") {
    std::mt19937 rng(11);
    // Few distinct values (order statistics lo and lo + 1 often in different buckets), wide
    // and mixed-sign ranges (many buckets), values straddling a bucket edge.
    const std::vector<std::vector<float>> pools = {{1.0f, 2.0f, 2.0f, 7.5f}, {-3.0f, -0.0f, 0.0f, 4.0f}};
    for (int trial = 0; trial < 300; ++trial) {
        const size_t n = 1 + rng() % 3000;
        std::vector<float> v(n);
        std::vector<uint8_t> skip(n);
        for (size_t i = 0; i < n; ++i) {
            switch (trial % 4) {
            case 0: v[i] = pools[0][rng() % 4]; break;
            case 1: v[i] = pools[1][rng() % 4]; break;
            case 2: v[i] = std::ldexp(float(rng() % 1000) - 500.0f, int(rng() % 40) - 20); break;
            default: v[i] = 1.0f + float(rng() % 64) * 0x1p-10f; break;  // 1 .. 1.06: one or two buckets
            }
            skip[i] = rng() % 3 == 0;
        }
        std::vector<float> kept;
        for (size_t i = 0; i < n; ++i)
            if (!skip[i]) kept.push_back(v[i]);
        for (float q : {0.0f, 0.01f, 0.37f, 0.5f, 0.99f, 1.0f}) {
            INFO("trial " << trial << ", n " << n << ", q " << q);
            float got = -1;
            CHECK(quantile_linear(v.data(), nullptr, int64_t(n), q, &got));
            CHECK(got == sorted_quantile(v, q));
            if (kept.empty()) {
                CHECK_FALSE(quantile_linear(v.data(), skip.data(), int64_t(n), q, &got));
            } else {
                CHECK(quantile_linear(v.data(), skip.data(), int64_t(n), q, &got));
                CHECK(got == sorted_quantile(kept, q));
            }
        }
    }
    float r = 0;
    const std::vector<float> with_nan = {1.0f, std::nanf(""), 3.0f};
    CHECK(quantile_linear(with_nan.data(), nullptr, 3, 0.5f, &r));
    CHECK(std::isnan(r));  // as torch.quantile
    const std::vector<uint8_t> skip_nan = {0, 1, 0};
    CHECK(quantile_linear(with_nan.data(), skip_nan.data(), 3, 0.5f, &r));
    CHECK(r == 2.0f);
    CHECK_THROWS_WITH(quantile_linear(std::vector<float>{}, 0.5f), "quantile of an empty set");
}

TEST_CASE("postprocess: quantile, cap and sky fill on small inputs") {
    // 1..101: rank 0.99·100 = 99 (in float32) -> exactly the 100th value.
    std::vector<float> v(101);
    for (int i = 0; i < 101; ++i) v[i] = float(101 - i);
    const std::vector<uint8_t> none(v.size(), 0);
    CHECK(non_sky_quantile(v.data(), none.data(), int64_t(v.size()), 0.99f) == doctest::Approx(100.0f).epsilon(1e-6));

    // Random values against a full sort with numpy's linear rule; sky pixels are left out.
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.0f, 50.0f);
    std::vector<float> d(5000);
    std::vector<uint8_t> sky(d.size());
    std::vector<float> kept;
    for (size_t i = 0; i < d.size(); ++i) {
        d[i] = u(rng), sky[i] = (rng() % 5) == 0;
        if (!sky[i]) kept.push_back(d[i]);
    }
    std::sort(kept.begin(), kept.end());
    const double pos = double(0.99f) * double(kept.size() - 1);
    const size_t lo = size_t(pos);
    const double want = kept[lo] + (pos - double(lo)) * (kept[lo + 1] - kept[lo]);
    CHECK(non_sky_quantile(d.data(), sky.data(), int64_t(d.size()), 0.99f) == doctest::Approx(want).epsilon(1e-6));

    const std::vector<uint8_t> all(4, 1);
    CHECK_THROWS_WITH(non_sky_quantile(d.data(), all.data(), 4, 0.99f),
                      "sky fill: every one of the 4 pixels is sky, so there is no depth to fill it with");

    // A whole clip: D_prior = 1, S_pix = 2, LiDAR = 3·D_c where present -> s_g = 3; the far
    // non-sky depths are capped at 400 for the sky; confidence 1 in the sky.
    const int n = 2 * 16 * 16;
    std::vector<float> prior(n, 1.0f), pix(n, 2.0f), conf(n, 5.0f), skymap(n, 0.0f), lidar(n, 0.0f);
    for (int i = 0; i < n; ++i) {
        if (i % 7 == 0) lidar[i] = 6.0f;
        if (i % 16 < 3) skymap[i] = 0.9f;  // three sky columns
        if (i % 16 == 15) prior[i] = 500.0f;  // far column: 99th percentile far above the cap
    }
    NestedInputs ni;
    ni.prior_depth = prior.data(), ni.pix_scale = pix.data(), ni.prior_conf = conf.data();
    ni.sky = skymap.data(), ni.lidar = lidar.data();
    ni.n_images = 2, ni.height = 16, ni.width = 16;
    const NestedOutputs out = postprocess_nested(ni);
    CHECK(out.roe.scale == 3.0f);
    CHECK(out.sky_depth == 400.0f);
    for (int i = 0; i < n; ++i) {
        if (skymap[i] >= 0.3f) {
            CHECK(out.depth[i] == 400.0f);
            CHECK(out.depth_conf[i] == 1.0f);
            CHECK(out.org_depth[i] == 3.0f);  // org_depth is not sky-filled
        } else {
            CHECK(out.depth[i] == 3.0f * 2.0f * prior[i]);
            CHECK(out.depth_conf[i] == 5.0f);
        }
    }

    ni.lidar = nullptr;
    CHECK_THROWS_WITH(postprocess_nested(ni), "post-processing: missing input (LiDAR depth)");
    ni.lidar = lidar.data();
    std::fill(lidar.begin(), lidar.end(), 0.0f);
    CHECK_THROWS_WITH(postprocess_nested(ni),
                      "ROE global scale: no usable LiDAR sample in the 2 views after masking (LiDAR > 0.2 m outside "
                      "the sky, positive predicted depth) and the 128x128 resize; cannot fit the metric scale");
}
