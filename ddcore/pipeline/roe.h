// ROE global scale s_g (pipeline.md §8, model.md §9.3): one metric scale per clip that maps the
// corrected relative depth D_c onto the LiDAR, fitted with a truncated L1 loss so outliers
// (moving objects, occlusion edges, reprojection errors) count at most `truncation` each.
#pragma once
#include <cstdint>
#include <vector>

namespace dd {

struct RoeFit {
    float scale = 0;      // s_g = y[index] / max(x[index], 1e-7)
    float loss = 0;       // objective sum_i min(trunc, w_i·|s_g·x_i − y_i|) at s_g
    int64_t index = 0;    // flat sample index whose ratio is s_g
    int64_t n_valid = 0;  // samples with w·x > 0 (those that enter the objective)
};

// Truncated-L1 scale fit (MoGe `align`, upstream semantics) on n samples x (prediction),
// y (target), w (weight, 0/1 in ROE): minimises f(a) = sum_i min(trunc, w_i·|a·x_i − y_i|) over the
// candidates a = y_i / max(x_i, 1e-7) that are local minima of f (left derivative < 0 ≤ right).
// O(n + m log m) for m valid samples: sort the ratios and kinks, prefix sums of w·x and w·y.
// Exact ties go to the largest flat index (upstream CPU behaviour). With no local minimum (e.g.
// no valid sample) it returns upstream's fallback, sample 0 — callers that need a real fit check
// n_valid.
RoeFit truncated_l1_scale(const float* x, const float* y, const float* w, int64_t n, float truncation = 1.0f);

// The per-view low-resolution samples ROE fits: masked nearest resize of (pred, gt, mask) of each
// of n_views height x width maps to res_h x res_w (selection by the mask), concatenated view-major.
struct RoeSamples {
    std::vector<float> pred, gt, weight;  // weight = 1 where the resize found a valid pixel
    std::vector<int32_t> src;             // source pixel (row·width + col) within its view
};
RoeSamples roe_downsample(const float* pred, const float* gt, const uint8_t* mask, int64_t n_views, int height,
                          int width, int res_h, int res_w);

struct RoeOptions {
    int resolution = 128;     // per-view low-res grid (resolution x resolution)
    float truncation = 1.0f;  // metres
    bool allow_empty = false; // true: reproduce upstream's fallback instead of failing
};

// s_g for one clip: pred = D_c, gt = raw LiDAR depth, mask = fit mask (LiDAR > 0.2 m & non-sky),
// each n_views x height x width. A clip with no valid sample after the resize is a dd::Error
// (upstream silently returns gt/pred at pixel 0, usually 0) unless options.allow_empty.
RoeFit roe_global_scale(const float* pred, const float* gt, const uint8_t* mask, int64_t n_views, int height,
                        int width, const RoeOptions& options = {});

} // namespace dd
