// ROE global scale: every roe-cases case, drivingdepth-tiny's roe.*, and the O(n log n) fit
// against a dense O(n^2) transcription of upstream's algorithm on random data.
#include <doctest/doctest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "pipeline/roe.h"
#include "tensor/error.h"
#include "tensor/safetensors.h"
#include "test_util.h"

using namespace dd;

namespace {

// Keys of the top-level JSON object (cases.json), skipping "_..." entries.
std::vector<std::string> top_level_keys(const std::string& text) {
    std::vector<std::string> keys;
    int depth = 0;
    for (size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (c == '{' || c == '[') ++depth;
        else if (c == '}' || c == ']') --depth;
        else if (c == '"') {
            const size_t end = text.find('"', i + 1);
            REQUIRE(end != std::string::npos);
            size_t k = end + 1;
            while (k < text.size() && std::isspace((unsigned char)text[k])) ++k;
            const std::string s = text.substr(i + 1, end - i - 1);
            if (depth == 1 && k < text.size() && text[k] == ':' && s[0] != '_') keys.push_back(s);
            i = end;
        }
    }
    return keys;
}

std::string read_text(const std::string& path) {
    std::ifstream f(path);
    REQUIRE(f.good());
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
}

bool rel_close(double a, double b, double rtol) { return std::fabs(a - b) <= rtol * std::max(1e-30, std::fabs(b)); }

// Upstream's algorithm written out densely (pipeline.md §8.3): derivatives and the objective by
// direct sums for every candidate, O(n^2). Float32 where upstream is float32; sums in double.
RoeFit dense_reference(const std::vector<float>& x0, const std::vector<float>& y0, const std::vector<float>& w) {
    const size_t n = x0.size();
    const float eps = 1e-7f;
    std::vector<float> x(n), y(n), A(n), B(n), C(n), wx(n);
    for (size_t i = 0; i < n; ++i) {
        const float s = x0[i] > 0 ? 1.0f : x0[i] < 0 ? -1.0f : 0.0f;
        x[i] = x0[i] * s, y[i] = y0[i] * s;
        wx[i] = w[i] * x[i];
        const float wy = w[i] * y[i];
        A[i] = y[i] / std::max(x[i], eps);
        B[i] = (wy - 1.0f) / std::max(wx[i], eps);
        C[i] = (wy + 1.0f) / std::max(wx[i], eps);
    }
    auto f = [&](float a) {
        double s = 0;
        for (size_t i = 0; i < n; ++i) s += std::min(std::fabs(a * x[i] - y[i]) * w[i], 1.0f);
        return s;
    };
    RoeFit best;
    double best_f = INFINITY;
    bool any = false;
    for (size_t i = 0; i < n; ++i) {
        const float a = A[i];
        double left = 0, right = 0;
        for (size_t j = 0; j < n; ++j) {
            left += wx[j] * (2.0 * (A[j] < a) - (B[j] < a) - (C[j] < a));
            right += wx[j] * (2.0 * (A[j] <= a) - (B[j] <= a) - (C[j] <= a));
        }
        if (!(left < 0 && right >= 0)) continue;
        const double fa = f(a);
        if (!any || fa <= best_f) {  // ascending i: "<=" leaves the largest index on ties
            any = true, best_f = fa;
            best.index = int64_t(i), best.scale = a, best.loss = float(fa);
        }
    }
    if (!any) best.index = 0, best.scale = A[0], best.loss = float(f(A[0]));
    return best;
}

} // namespace

TEST_CASE("ROE: every roe-cases case (scale, loss, index, low-res samples)") {
    const std::string dir = ddtest::data_dir() + "/roe-cases";
    const std::vector<std::string> cases = top_level_keys(read_text(dir + "/cases.json"));
    CHECK(cases.size() == 13);
    auto in = SafetensorsFile::open(dir + "/inputs.safetensors");
    auto ex = SafetensorsFile::open(dir + "/expected.safetensors");
    const int R = 128;
    for (const std::string& name : cases) {
        CAPTURE(name);
        const SafetensorsTensor& pt = in->get(name + ".pred");
        REQUIRE(pt.shape.size() == 4);
        const int64_t B = pt.shape[0], N = pt.shape[1];
        const int H = int(pt.shape[2]), W = int(pt.shape[3]);
        const std::vector<float> pred = in->to_floats(name + ".pred"), gt = in->to_floats(name + ".gt");
        const std::vector<float> maskf = in->to_floats(name + ".mask");
        std::vector<uint8_t> mask(maskf.begin(), maskf.end());
        const std::vector<float> e_scale = ex->to_floats(name + ".scale"), e_loss = ex->to_floats(name + ".loss");
        const std::vector<float> e_index = ex->to_floats(name + ".index");
        const std::vector<float> lr_valid = ex->to_floats(name + ".lr_valid");  // rows [b, flat, n, row, col]
        const std::vector<float> lr_pred = ex->to_floats(name + ".lr_valid_pred"), lr_gt = ex->to_floats(name + ".lr_valid_gt");
        const size_t per = size_t(N) * H * W;
        for (int64_t b = 0; b < B; ++b) {
            CAPTURE(b);
            RoeOptions opt;
            opt.allow_empty = true;
            const RoeFit fit = roe_global_scale(pred.data() + b * per, gt.data() + b * per, mask.data() + b * per, N, H,
                                                W, opt);

            // The low-res samples: same valid set, same source pixels, same values.
            const RoeSamples s = roe_downsample(pred.data() + b * per, gt.data() + b * per, mask.data() + b * per, N, H,
                                                W, R, R);
            int64_t n_ref = 0, bad = 0;
            for (size_t r = 0; r < lr_pred.size(); ++r) {
                if (int64_t(lr_valid[r * 5]) != b) continue;
                ++n_ref;
                const size_t flat = size_t(lr_valid[r * 5 + 1]);
                const int32_t src = int32_t(lr_valid[r * 5 + 3]) * W + int32_t(lr_valid[r * 5 + 4]);
                if (s.weight[flat] != 1.0f || s.src[flat] != src || s.pred[flat] != lr_pred[r] || s.gt[flat] != lr_gt[r])
                    ++bad;
            }
            CHECK(bad == 0);
            CHECK(std::count(s.weight.begin(), s.weight.end(), 1.0f) == n_ref);
            CHECK(fit.n_valid <= n_ref);  // valid samples with pred = 0 drop out of the fit

            // Exact ties follow upstream CPU (largest index); a different pick is only acceptable
            // with the same objective.
            if (fit.index != int64_t(e_index[b])) {
                MESSAGE("picked index " << fit.index << " instead of " << int64_t(e_index[b]));
                CHECK(rel_close(fit.loss, e_loss[b], 1e-6));
            }
            CHECK(fit.index == int64_t(e_index[b]));
            CHECK(rel_close(fit.scale, e_scale[b], 1e-6));
            CHECK(std::fabs(fit.loss - e_loss[b]) <= 1e-5 * std::max(1.0f, e_loss[b]));
            MESSAGE(std::setprecision(8) << name << "[" << b << "]: s_g " << fit.scale << " (expected " << e_scale[b] << "), loss " << fit.loss
                         << " (" << e_loss[b] << "), index " << fit.index << " (" << int64_t(e_index[b]) << "), "
                         << fit.n_valid << " valid");
        }
    }
}

TEST_CASE("ROE: an empty mask is an error unless upstream's fallback is asked for") {
    auto in = SafetensorsFile::open(ddtest::data_dir() + "/roe-cases/inputs.safetensors");
    const std::vector<float> pred = in->to_floats("all_invalid_nonzero_gt.pred");
    const std::vector<float> gt = in->to_floats("all_invalid_nonzero_gt.gt");
    const std::vector<uint8_t> mask(pred.size(), 0);
    CHECK_THROWS_WITH(roe_global_scale(pred.data(), gt.data(), mask.data(), 2, 21, 35),
                      "ROE global scale: no usable LiDAR sample in the 2 views after masking (LiDAR > 0.2 m outside "
                      "the sky, positive predicted depth) and the 128x128 resize; cannot fit the metric scale");
    RoeOptions opt;
    opt.allow_empty = true;
    const RoeFit fit = roe_global_scale(pred.data(), gt.data(), mask.data(), 2, 21, 35, opt);
    CHECK(fit.n_valid == 0);
    CHECK(fit.index == 0);
    CHECK(fit.scale == 3.0f);  // gt_lr[0] / pred_lr[0], ignoring the mask
    const float one = 1.0f;
    CHECK_THROWS_WITH(truncated_l1_scale(&one, &one, &one, 0), "ROE scale fit: no samples (n = 0)");
}

TEST_CASE("ROE: drivingdepth-tiny roe.* (1334 samples, s_g 2.9971890 or its documented neighbour)") {
    auto in = SafetensorsFile::open(ddtest::data_dir() + "/drivingdepth-tiny/inputs.safetensors");
    auto ex = SafetensorsFile::open(ddtest::data_dir() + "/drivingdepth-tiny/expected.safetensors");
    const std::vector<float> pred = ex->to_floats("anyview.depth_corrected");  // D_c (1, 12, 42, 70)
    const std::vector<float> lidar = in->to_floats("sparse_depth");
    const std::vector<float> maskf = ex->to_floats("roe.align_mask");
    const std::vector<uint8_t> mask(maskf.begin(), maskf.end());
    const int N = 12, H = 42, W = 70, R = 128;

    const RoeFit fit = roe_global_scale(pred.data(), lidar.data(), mask.data(), N, H, W);
    const float e_scale = ex->to_floats("roe.scale")[0], e_loss = ex->to_floats("roe.loss")[0];
    const int64_t e_index = int64_t(ex->to_floats("roe.index")[0]);
    MESSAGE(std::setprecision(8) << "tiny: s_g " << fit.scale << " (expected " << e_scale << "), loss " << fit.loss << " (" << e_loss
                         << "), index " << fit.index << " (" << e_index << "), n_valid " << fit.n_valid);
    CHECK(fit.n_valid == 1334);
    if (fit.index == e_index) {
        CHECK(fit.scale == e_scale);
        CHECK(rel_close(fit.loss, e_loss, 1e-5));
    } else {  // README: the neighbour 2.9973291 (loss 614.38973) is acceptable
        CHECK(rel_close(fit.scale, e_scale, 2e-4));
        CHECK(rel_close(fit.loss, 614.38973, 1e-5));
    }

    // The low-res samples equal the fixture's, and the fit on exactly those picks the same sample.
    const std::vector<float> lr_valid = ex->to_floats("roe.lr_valid");
    const std::vector<float> lr_pred = ex->to_floats("roe.lr_valid_pred"), lr_gt = ex->to_floats("roe.lr_valid_gt");
    REQUIRE(lr_pred.size() == 1334);
    const RoeSamples s = roe_downsample(pred.data(), lidar.data(), mask.data(), N, H, W, R, R);
    int bad = 0;
    for (size_t r = 0; r < lr_pred.size(); ++r) {
        const size_t flat = size_t(lr_valid[r * 5 + 1]);
        const int32_t src = int32_t(lr_valid[r * 5 + 3]) * W + int32_t(lr_valid[r * 5 + 4]);
        if (s.weight[flat] != 1.0f || s.src[flat] != src || s.pred[flat] != lr_pred[r] || s.gt[flat] != lr_gt[r]) ++bad;
    }
    CHECK(bad == 0);
    const std::vector<float> ones(lr_pred.size(), 1.0f);
    const RoeFit compact = truncated_l1_scale(lr_pred.data(), lr_gt.data(), ones.data(), int64_t(lr_pred.size()));
    CHECK(int64_t(lr_valid[compact.index * 5 + 1]) == fit.index);
    CHECK(compact.scale == fit.scale);
}

TEST_CASE("ROE: the O(n log n) fit equals the dense O(n^2) upstream algorithm on random data") {
    std::mt19937 rng(1234);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    int n_cases = 0;
    for (int trial = 0; trial < 60; ++trial) {
        CAPTURE(trial);
        const int n = 50 + int(rng() % 700);
        const bool integer = trial % 3 == 0;  // small integers: many exact ties in ratios and objectives
        const float scale = 0.5f + 5.0f * u(rng);
        std::vector<float> x(n), y(n), w(n);
        for (int i = 0; i < n; ++i) {
            if (integer) {
                x[i] = float(1 + rng() % 4);
                y[i] = float(rng() % 12);
            } else {
                x[i] = 0.5f + 30.0f * u(rng);
                y[i] = u(rng) < 0.6f ? scale * x[i] * (1.0f + 0.02f * (u(rng) - 0.5f)) : 80.0f * u(rng);
            }
            const float r = u(rng);
            if (r < 0.05f) x[i] = 0.0f;        // sign(x) = 0 drops the sample
            else if (r < 0.10f) x[i] = -x[i];  // sign step flips it
            w[i] = u(rng) < 0.7f ? 1.0f : 0.0f;
        }
        if (trial == 1) std::fill(w.begin(), w.end(), 0.0f);  // no valid sample: fallback 0
        const RoeFit fast = truncated_l1_scale(x.data(), y.data(), w.data(), n);
        const RoeFit dense = dense_reference(x, y, w);
        CHECK(fast.index == dense.index);
        CHECK(fast.scale == dense.scale);
        CHECK(rel_close(fast.loss, dense.loss, 1e-6));
        ++n_cases;
    }
    MESSAGE(n_cases << " random cases agree with the dense reference");
}

TEST_CASE("ROE: full-size clip timing (24 views of 280x504 -> 24 x 128 x 128 samples)") {
    const int N = 24, H = 280, W = 504;
    const size_t n = size_t(N) * H * W;
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<float> pred(n), lidar(n, 0.0f);
    std::vector<uint8_t> mask(n, 0);
    for (size_t i = 0; i < n; ++i) {
        pred[i] = 1.0f + 20.0f * u(rng);
        if (u(rng) < 0.08f) {  // ~8 % of pixels carry LiDAR, 70 % of it consistent with scale 3
            lidar[i] = u(rng) < 0.7f ? 3.0f * pred[i] * (1.0f + 0.02f * (u(rng) - 0.5f)) : 0.3f + 79.0f * u(rng);
            mask[i] = 1;
        }
    }
    const auto t0 = std::chrono::steady_clock::now();
    const RoeFit fit = roe_global_scale(pred.data(), lidar.data(), mask.data(), N, H, W);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    MESSAGE("full-size ROE: " << fit.n_valid << " valid of " << N * 128 * 128 << " samples, s_g " << fit.scale
                              << ", " << ms << " ms");
    CHECK(std::fabs(fit.scale - 3.0f) < 0.03f);
}
