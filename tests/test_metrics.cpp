// The paper's metrics (pipeline.md §11) against values computed by hand on small arrays, the
// aggregation weights, and dd-eval's alignment / cap protocol.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "pipeline/eval_protocol.h"
#include "pipeline/metrics.h"
#include "pipeline/metrics_summary.h"
#include "pipeline/numpy_sum.h"
#include "pipeline/percentile.h"

#include <nlohmann/json.hpp>

using namespace dd;

namespace {
const double kNaN = std::numeric_limits<double>::quiet_NaN();
// torch's float32 mean of a 0/1 mask, ×100 in double (how upstream's percentages round).
double pct(int k, int n) { return double(float(k) / float(n)) * 100.0; }
} // namespace

TEST_CASE("metrics: AbsRel, δ1, δ0.5, AbsIn02 and n_pixels by hand") {
    //        valid views of (g, p):            |p−g|/g   r = max(p/g, g/p)   |p−g| < 0.2
    // i=0    (1, 1.1)                          0.1       1.1                 yes
    // i=1    (2, 2)                            0         1                   yes
    // i=2    (4, 3)                            0.25      1.3333              no
    // i=3    (10, 20)                          1         2                   no
    // i=4    (5, 6)                            0.2       1.2                 no
    // i=5    (4, 5)                            0.25      1.25 (not < 1.25)   no
    // i=6    g = 0 → invalid;  i=7  p = 0 → invalid;  i=8 sky → invalid (its error would be 9).
    const float g[] = {1, 2, 4, 10, 5, 4, 0, 5, 1};
    const float p[] = {1.1f, 2, 3, 20, 6, 5, 5, 0, 10};
    const uint8_t sky[] = {0, 0, 0, 0, 0, 0, 0, 0, 1};
    const auto m = depth_metrics(p, g, sky, 9);
    REQUIRE(m.has_value());
    CHECK(m->n_pixels == 6);
    // AbsRel = (0.1 + 0 + 0.25 + 1 + 0.2 + 0.25)/6 = 1.8/6 = 0.3 (float32 terms, float32 result).
    CHECK(m->absrel == doctest::Approx(0.3).epsilon(1e-7));
    CHECK(m->absrel == double(float(m->absrel)));
    // δ1: r < 1.25 for i = 0, 1, 4 → 3/6; δ0.5: r < 1.1180340 for i = 0, 1 → 2/6; AbsIn02: i = 0, 1 → 2/6.
    CHECK(m->delta1 == pct(3, 6));  // 50 exactly
    CHECK(m->delta1 == 50.0);
    CHECK(m->delta05 == pct(2, 6));  // float32(1/3)·100 = 33.33333432674408
    CHECK(m->delta05 == doctest::Approx(33.333334).epsilon(1e-7));
    CHECK(m->absin02 == pct(2, 6));

    // δ0.5's threshold is float32(√1.25) = 1.11803400516510: a ratio of 1.118 counts.
    const float g2[] = {1}, p2[] = {1.118f};
    CHECK(depth_metrics(p2, g2, nullptr, 1)->delta05 == 100.0);
    // Without a sky mask the ninth pixel counts: n = 7, AbsRel = (1.8 + 9)/7.
    CHECK(depth_metrics(p, g, nullptr, 9)->n_pixels == 7);
    CHECK(depth_metrics(p, g, nullptr, 9)->absrel == doctest::Approx(10.8 / 7).epsilon(1e-7));
    // No valid pixel: no metrics (upstream: null, the view is skipped).
    const float zero[] = {0, 0};
    CHECK(!depth_metrics(zero, zero, nullptr, 2).has_value());
}

TEST_CASE("metrics: Sobel magnitude on a 4x4 image, reflect-101 borders") {
    // a =  1 2 4 7      reflect-101: row −1 → row 1, row 4 → row 2; same for columns.
    //      0 1 3 6
    //      2 2 2 2
    //      5 0 1 9
    const float a[16] = {1, 2, 4, 7, 0, 1, 3, 6, 2, 2, 2, 2, 5, 0, 1, 9};
    const std::vector<float> g = sobel_magnitude(a, 4, 4);
    auto at = [&](int y, int x) { return g[size_t(y) * 4 + x]; };
    // gx = Σ_r w_r·(a[r][x+1] − a[r][x−1]), gy = Σ_c w_c·(a[y+1][c] − a[y−1][c]), w = 1, 2, 1.
    // (0,0): columns −1 and 1 coincide, rows −1 and 1 coincide → gx = gy = 0.
    CHECK(at(0, 0) == 0.0f);
    // (0,1): gx = (3−0) + 2(4−1) + (3−0) = 12 (rows 1, 0, 1); gy = 0 (rows 1 and 1).
    CHECK(at(0, 1) == 12.0f);
    // (1,0): gx = 0; gy = (a20−a01... columns 1, 0, 1): (2−2) + 2(2−1) + (2−2) = 2.
    CHECK(at(1, 0) == 2.0f);
    // (1,2): gx = (7−2) + 2(6−1) + (2−2) = 15; gy = (2−2) + 2(2−4) + (2−7) = −9 → √306.
    CHECK(at(1, 2) == float(std::sqrt(306.0)));
    // (2,1): gx = (3−0) + 2(2−2) + (1−5) = −1; gy = (5−0) + 2(0−1) + (1−3) = 1 → √2.
    CHECK(at(2, 1) == float(std::sqrt(2.0)));
    // (2,3): gx = 0 (columns 2 and 4→2); gy = (1−3) + 2(9−6) + (1−3) = 2.
    CHECK(at(2, 3) == 2.0f);
    // (3,1): gy = 0 (rows 2 and 4→2); gx = (2−2) + 2(1−5) + (2−2) = −8.
    CHECK(at(3, 1) == 8.0f);
    CHECK(at(3, 3) == 0.0f);
    // One row / one column: every neighbour index reflects onto the pixel itself or its neighbour.
    const float row[4] = {0, 1, 3, 6};
    CHECK(sobel_magnitude(row, 4, 1) == std::vector<float>{0, 12, 20, 0});  // gx = 4·(a[x+1] − a[x−1])
    CHECK(sobel_magnitude(row, 1, 4) == std::vector<float>{0, 12, 20, 0});
}

TEST_CASE("metrics: Spearman on known permutations, stable tie ranks") {
    const float a[] = {10, 20, 30, 40, 50}, b[] = {2, 1, 4, 3, 5}, r[] = {5, 4, 3, 2, 1};
    // ranks b = 2 1 4 3 5 → d = −1 1 −1 1 0, Σd² = 4 → ρ = 1 − 6·4/(5·24) = 0.8.
    CHECK(spearman_rho(a, b, 5) == doctest::Approx(0.8).epsilon(1e-15));
    CHECK(spearman_rho(a, r, 5) == -1.0);
    CHECK(spearman_rho(a, a, 5) == 1.0);
    // Ties ranked in array order: (1, 1, 2) → ranks 1 2 3, so against (3, 2, 1): d = −2 0 2,
    // ρ = 1 − 6·8/(3·8) = −1; against (1, 2, 3): ρ = 1.
    const float t[] = {1, 1, 2}, up[] = {1, 2, 3}, down[] = {3, 2, 1};
    CHECK(spearman_rho(t, up, 3) == 1.0);
    CHECK(spearman_rho(t, down, 3) == -1.0);
    CHECK(std::isnan(spearman_rho(a, b, 1)));
}

TEST_CASE("metrics: numpy-linear percentile and the edge contrast ratio") {
    std::vector<float> v = {9, 3, 0, 7, 1, 8, 2, 6, 5, 4};
    // (n − 1)·0.9 = 8.1 → 8 + (9 − 8)·0.1; 8.55 → γ ≥ 0.5 → 9 − 1·0.45; q = 100 → max; q = 0 → min.
    CHECK(percentile_linear(v, 90) == doctest::Approx(8.1).epsilon(1e-14));
    CHECK(percentile_linear(v, 95) == doctest::Approx(8.55).epsilon(1e-14));
    CHECK(percentile_linear(v, 100) == 9.0);
    CHECK(percentile_linear(v, 0) == 0.0);
    std::vector<float> one = {4};
    CHECK(percentile_linear(one, 90) == 4.0);

    // a = 0..9, b = 1 except b[9] = 10: τ = 8.1 → edge = {9} → 10 / (1 + 1e-8).
    std::vector<float> a(10), b(10, 1.0f);
    for (int i = 0; i < 10; ++i) a[size_t(i)] = float(i);
    b[9] = 10;
    CHECK(edge_contrast_ratio(a, b, 90) == 10.0 / (1.0 + 1e-8));
    // All equal: τ = 3 → every value is an edge, the other side is empty → NaN.
    CHECK(std::isnan(edge_contrast_ratio({3, 3, 3, 3}, {1, 2, 3, 4}, 90)));
    // τ is compared in float32: for (1, 1 + ulp) at q = 10, τ = 1 + 0.1 ulp rounds to 1, so both
    // values are edges and the ratio is NaN (a float64 comparison would have split them).
    const float up = std::nextafter(1.0f, 2.0f);
    CHECK(std::isnan(edge_contrast_ratio({1.0f, up}, {1, 2}, 10)));
    CHECK(edge_contrast_ratio({1.0f, up}, {1, 2}, 90) == doctest::Approx(2.0).epsilon(1e-7));  // τ → 1 + ulp
}

TEST_CASE("metrics: gradient metrics on a one-row image, with and without sky") {
    // gray = 0 1 3 6 → gi = 4·(a[x+1] − a[x−1]) with reflect-101 = 0 12 20 0.
    // pred = 1 2 9 3 → gd = 0 32 4 0.
    const float gray[] = {0, 1, 3, 6}, pred[] = {1, 2, 9, 3};
    const GradientMetrics m = gradient_metrics(pred, gray, nullptr, 4, 1);
    // Stable ranks: gi 0 12 20 0 → 1 3 4 2; gd 0 32 4 0 → 1 4 3 2; Σd² = 2 → 1 − 12/60 = 0.8.
    CHECK(m.spearman == doctest::Approx(0.8).epsilon(1e-15));
    // τ = p90(0 0 12 20) = 20 − 8·0.3 = 17.6 → edge {x=2}: gd 4; rest gd 0 32 0 → mean 32/3.
    CHECK(m.edge_cr == doctest::Approx(4.0 / (32.0 / 3.0 + 1e-8)).epsilon(1e-7));  // 0.375
    // τd = p90(0 0 4 32) = 32 − 28·0.3 = 23.6 → edge {x=1}: gi 12; rest gi 0 20 0 → mean 20/3.
    CHECK(m.rev_edge_cr == doctest::Approx(12.0 / (20.0 / 3.0 + 1e-8)).epsilon(1e-7));  // 1.8

    // Sky at x = 3: Sobel runs on the whole image, then gi = 0 12 20, gd = 0 32 4.
    const uint8_t sky[] = {0, 0, 0, 1};
    const GradientMetrics s = gradient_metrics(pred, gray, sky, 4, 1);
    CHECK(s.spearman == doctest::Approx(0.5).epsilon(1e-15));  // ranks 1 2 3 vs 1 3 2: 1 − 12/24
    // τ = p90(0 12 20) = 20 − 8·0.2 = 18.4 → gd 4 / mean(0, 32) = 4/16.
    CHECK(s.edge_cr == doctest::Approx(0.25).epsilon(1e-7));
    // τd = p90(0 4 32) = 32 − 28·0.2 = 26.4 → gi 12 / mean(0, 20) = 1.2.
    CHECK(s.rev_edge_cr == doctest::Approx(1.2).epsilon(1e-7));

    // Constant depth: gd ≡ 0 → EdgeCR = 0/(0 + 1e-8) = 0; τd = 0 makes every pixel a depth edge → NaN.
    const float flat[] = {5, 5, 5, 5};
    const GradientMetrics f = gradient_metrics(flat, gray, nullptr, 4, 1);
    CHECK(f.edge_cr == 0.0);
    CHECK(std::isnan(f.rev_edge_cr));
    // All sky: nothing left → NaN everywhere.
    const uint8_t all_sky[] = {1, 1, 1, 1};
    const GradientMetrics e = gradient_metrics(pred, gray, all_sky, 4, 1);
    CHECK((std::isnan(e.spearman) && std::isnan(e.edge_cr) && std::isnan(e.rev_edge_cr)));
}

TEST_CASE("metrics: grey image and de-normalisation as the saver builds them") {
    // gray = ((r + g) + b)/3·255 in float32: (0.2 + 0.4 + 0.6)/3·255 = 102.
    const float rgb[] = {0.2f, 0.4f, 0.6f, 1.0f, 1.0f, 1.0f};
    const std::vector<float> g = gray_from_rgb01(rgb, 2);
    CHECK(g[0] == doctest::Approx(102.0).epsilon(1e-6));
    CHECK(g[1] == 255.0f);
    // max > 1 (not a [0, 1] image): no ×255, as upstream's `if img_gray.max() <= 1.0`.
    const float big[] = {3, 3, 3};
    CHECK(gray_from_rgb01(big, 1)[0] == 3.0f);
    // uint8 → normalise → de-normalise stays within float32 rounding of u/255 and clamps to [0, 1].
    const uint8_t u8[] = {0, 128, 255};
    const std::vector<float> back = rgb01_from_rgb8(u8, 1);
    CHECK(back[0] == 0.0f);
    CHECK(back[1] == doctest::Approx(128.0 / 255.0).epsilon(1e-6));
    CHECK(back[2] <= 1.0f);
    CHECK(back[2] == doctest::Approx(1.0).epsilon(1e-6));
    // CHW normalised input: x = 0 → the channel mean.
    const std::vector<float> chw(3, 0.0f);
    const std::vector<float> hwc = rgb01_from_normalized_chw(chw.data(), 1, 1);
    CHECK(hwc == std::vector<float>{0.485f, 0.456f, 0.406f});
}

TEST_CASE("metrics: view_metrics bundles both and skips views without valid pixels") {
    const float gray[] = {0, 1, 3, 6}, pred[] = {1, 2, 9, 3}, gt[] = {1, 0, 0, 0}, none[] = {0, 0, 0, 0};
    const auto v = view_metrics(pred, gt, nullptr, gray, 4, 1);
    REQUIRE(v.has_value());
    CHECK(v->depth.n_pixels == 1);
    CHECK(v->depth.absrel == 0.0);
    CHECK(v->has_gradient);
    CHECK(v->gradient.spearman == doctest::Approx(0.8));
    CHECK(!view_metrics(pred, none, nullptr, gray, 4, 1).has_value());  // no gradients either
    CHECK(!view_metrics(pred, gt, nullptr, nullptr, 4, 1)->has_gradient);
}

TEST_CASE("metrics: aggregation is pixel-weighted for depth, a NaN-skipping mean for gradients") {
    auto vm = [](double absrel, double d1, int64_t n, double sp, double ec) {
        ViewMetrics m;
        m.depth.absrel = absrel, m.depth.delta1 = d1, m.depth.delta05 = d1, m.depth.absin02 = d1, m.depth.n_pixels = n;
        m.has_gradient = true;
        m.gradient.spearman = sp, m.gradient.edge_cr = ec, m.gradient.rev_edge_cr = kNaN;
        return m;
    };
    std::vector<MetricRecord> r = {
        {"CAM_A", "0", vm(0.1, 90, 100, 0.5, 2)},
        {"CAM_B", "0", vm(0.4, 50, 300, kNaN, 4)},
        {"CAM_A", "1", vm(0.2, 80, 100, 0.3, kNaN)},
        {"CAM_B", "1", std::nullopt},  // no valid pixel: left out everywhere
    };
    const MetricsSummary s = summarize_metrics(r);
    REQUIRE(s.all.has_value());
    // AbsRel = (0.1·100 + 0.4·300 + 0.2·100)/500 = 150/500; δ1 = (9000 + 15000 + 8000)/500 = 64.
    CHECK(s.all->absrel == doctest::Approx(0.3).epsilon(1e-15));
    CHECK(s.all->delta1 == doctest::Approx(64.0).epsilon(1e-15));
    CHECK(s.all->n_samples == 3);
    CHECK(s.all->n_pixels == 500);
    CHECK(*s.all->spearman == doctest::Approx(0.4).epsilon(1e-15));  // mean(0.5, 0.3), NaN skipped
    CHECK(*s.all->edge_cr == 3.0);                                   // mean(2, 4)
    CHECK(!s.all->rev_edge_cr.has_value());                          // only NaNs: key absent
    REQUIRE(s.per_camera.size() == 2);
    CHECK(s.per_camera[0].first == "CAM_A");
    CHECK(s.per_camera[0].second.absrel == doctest::Approx(0.15).epsilon(1e-15));  // (10 + 20)/200
    CHECK(s.per_camera[1].second.n_samples == 1);
    CHECK(!s.per_camera[1].second.spearman.has_value());
    REQUIRE(s.per_frame.size() == 2);
    CHECK(s.per_frame[0].second.absrel == doctest::Approx(0.325).epsilon(1e-15));  // (10 + 120)/400
    CHECK(s.per_frame[1].second.absrel == doctest::Approx(0.2).epsilon(1e-15));

    // Frame labels that are integers sort numerically ("2" before "10"), others by name.
    std::vector<MetricRecord> f = {{"c", "10", vm(0.1, 1, 1, 0, 0)}, {"c", "2", vm(0.1, 1, 1, 0, 0)}};
    CHECK(summarize_metrics(f).per_frame[0].first == "2");

    // JSON keys as upstream's summary.json.
    const nlohmann::json j = average_to_json(s.all);
    CHECK(j.at("delta0.5").get<double>() == doctest::Approx(64.0));
    CHECK(j.at("n_samples").get<int>() == 3);
    CHECK(!j.contains("rev_edge_cr"));
    CHECK(metrics_to_json(r[3].metrics).is_null());
    CHECK(metrics_to_json(r[1].metrics).at("spearman").is_null());  // NaN → null
    CHECK(average_to_json(std::nullopt).empty());
}

TEST_CASE("metrics: numpy pairwise summation order") {
    // float32, ulp(1e8) = 8. Sequentially every +4 is a tie that rounds back to 1e8. numpy's
    // pairwise loop (9 values: r0..r7 = the first 8, then the tail) computes
    // ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)) + a8 = ((1e8 + 8) + 16) + 4 = 100000028 → 100000032
    // (tie to even) — numpy: np.float32([1e8] + [4]*8).sum() == 100000032.
    std::vector<float> v = {1e8f, 4, 4, 4, 4, 4, 4, 4, 4};
    float seq = 0;
    for (float x : v) seq += x;
    CHECK(seq == 1e8f);
    CHECK(numpy_pairwise_sum(v.data(), v.size()) == 100000032.0f);
    // Above 128 values the halves split at a multiple of 8 and recurse; numpy (2.4) gives these sums
    // for [1e8] + [4]*(n − 1) (a plain float32 loop would stay at 1e8).
    for (auto [n, want] : {std::pair{129, 100000480.0f}, std::pair{201, 100000752.0f}, std::pair{20000, 100079960.0f}}) {
        std::vector<float> w(size_t(n), 4.0f);
        w[0] = 1e8f;
        CHECK(numpy_pairwise_sum(w.data(), w.size()) == want);
    }
    CHECK(std::isnan(numpy_mean(v.data(), 0)));
}

TEST_CASE("eval protocol: truncated-L1 alignment per group and the depth cap") {
    // pred = 2·gt except one outlier: the fit ignores it (cost ≤ 1 m) and finds s = 0.5.
    const float gt[] = {10, 20, 30, 40, 50}, pred[] = {20, 40, 60, 80, 5};
    EvalOptions o;
    o.align = AlignMode::View;
    o.cap = 0;
    const EvalView v{pred, gt, nullptr, 5};
    const ScaleFit fit = fit_eval_scale({v}, o);
    CHECK(fit.scale == 0.5);
    CHECK(fit.n_fit == 5);
    // Cap 45: g ≥ 45 is not fitted / not scored; predictions are clamped to the cap.
    o.cap = 45;
    CHECK(fit_eval_scale({v}, o).n_fit == 4);
    const EvalArrays a = prepare_eval_view(v, 0.5, o);
    CHECK(a.pred_aligned == std::vector<float>{10, 20, 30, 40, 2.5f});
    CHECK(a.gt_capped == std::vector<float>{10, 20, 30, 40, 0});
    const float p2[] = {10, 100, 30, 40, 50};
    const EvalArrays b = prepare_eval_view(EvalView{p2, gt, nullptr, 5}, 1.0, o);
    CHECK(b.pred_capped == std::vector<float>{10, 45, 30, 40, 45});
    CHECK(b.pred_aligned[1] == 100);  // the gradient metrics see the uncapped prediction
    // align none: scale 1, nothing fitted.
    o.align = AlignMode::None;
    CHECK(fit_eval_scale({v}, o).scale == 1.0);
    CHECK(fit_eval_scale({v}, o).n_fit == 0);
    AlignMode m;
    CHECK(align_mode_from_name("clip", &m));
    CHECK(m == AlignMode::Clip);
    CHECK(!align_mode_from_name("frame", &m));
}
