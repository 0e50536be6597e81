// The paper's evaluation metrics exactly as the upstream saver computes them (pipeline.md §11,
// saver.compute_per_view_metrics / compute_grad_metrics / merge_inference_jsons), per view.
// Aggregation over views is in metrics_summary.h, the dd-eval protocol (alignment, cap) in
// eval_protocol.h. All maps are row-major height x width.
#pragma once
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

namespace dd {

// Depth metrics on valid = (g > 0) & (p > 0) & ~sky, in float32 per pixel as torch does:
//   AbsRel  = mean(|p − g| / max(g, 1e-6))
//   δ1      = 100·mean(r < 1.25),  r = max(p / max(g, 1e-6), g / max(p, 1e-6))
//   δ0.5    = 100·mean(r < float32(√1.25))
//   AbsIn02 = 100·mean(|p − g| < float32(0.2))
// The means are rounded to float32 like torch's .mean() (AbsRel's sum is taken in double, so it
// can differ from torch's float32 cascade sum in the last bit; the δ / AbsIn02 counts are exact).
struct DepthMetrics {
    double absrel = 0, delta1 = 0, delta05 = 0, absin02 = 0;  // δ and AbsIn02 in percent
    int64_t n_pixels = 0;
};
// nullopt when no pixel is valid (upstream skips the view: metrics null). sky may be null.
std::optional<DepthMetrics> depth_metrics(const float* pred, const float* gt, const uint8_t* sky, size_t n);

// sqrt(Sx² + Sy²) of OpenCV Sobel(ksize 3, CV_64F) — kernels [−1 0 1; −2 0 2; −1 0 1] and its
// transpose, border BORDER_REFLECT_101 (…, 2, 1 | 0, 1, 2, … | n−2, n−3, …) — in float64, cast
// to float32.
std::vector<float> sobel_magnitude(const float* a, int width, int height);

// Spearman ρ = 1 − 6·Σd²/(n(n² − 1)) with ranks 1..n from an argsort of each array. Ties:
// upstream's np.argsort (introsort / SIMD sort, not stable) gives tied values arbitrary distinct
// ranks, so tie ranks are implementation-defined there; we use the stable rule — tied values are
// ranked in their order in the array (np.argsort(kind="stable")). NaN when n < 2.
double spearman_rho(const float* a, const float* b, size_t n);

// The saver's grey image: img = de-normalised RGB in [0, 1] (HWC float32); gray = mean over RGB in
// float32 ((r + g) + b)/3, ×255 when max(gray) ≤ 1 (always, for a clamped image).
std::vector<float> gray_from_rgb01(const float* rgb01, size_t n_pixels);
// img from the network input: clamp(x·std + mean, 0, 1) per channel in float32 (the runner's
// de-normalisation), x being ImageNet-normalised CHW (3, H, W). Returns HWC.
std::vector<float> rgb01_from_normalized_chw(const float* chw, int width, int height);
// img from 8-bit RGB (HWC): the dataset's normalisation (u/255 − mean)/std followed by the runner's
// de-normalisation, all in float32, so the grey image equals upstream's for the same uint8 image.
std::vector<float> rgb01_from_rgb8(const uint8_t* rgb, size_t n_pixels);

// Gradient metrics on gi = Sobel(gray), gd = Sobel(pred) (pred including sky-filled pixels),
// then restricted to the non-sky pixels (flattened row-major):
//   spearman    = spearman_rho(gi, gd)
//   edge_cr     = mean(gd[gi ≥ τ]) / (mean(gd[gi < τ]) + 1e-8),   τ  = np.percentile(gi, 90)
//   rev_edge_cr = mean(gi[gd ≥ τd]) / (mean(gi[gd < τd]) + 1e-8), τd = np.percentile(gd, 90)
// τ is computed as numpy 1.x does (percentile.h) and compared in float32 (numpy 1.x casts the
// float64 scalar to the array's float32); the means are numpy's float32 pairwise means. NaN
// for an empty side or when no pixel is left (all sky).
// The contrast ratio both use: mean(b[a ≥ τ]) / (mean(b[a < τ]) + 1e-8), τ = np.percentile(a, q),
// with τ rounded to float32 for the comparison; NaN for an empty side.
double edge_contrast_ratio(const std::vector<float>& a, const std::vector<float>& b, double q);

struct GradientMetrics {
    double spearman = 0, edge_cr = 0, rev_edge_cr = 0;
};
GradientMetrics gradient_metrics(const float* pred, const float* gray, const uint8_t* sky, int width, int height,
                                 double edge_percentile = 90.0);

// compute_per_view_metrics: depth metrics, plus gradient metrics when gray is given. nullopt when
// no pixel is valid for the depth metrics (upstream then computes nothing, gradients included).
struct ViewMetrics {
    DepthMetrics depth;
    bool has_gradient = false;
    GradientMetrics gradient;
};
std::optional<ViewMetrics> view_metrics(const float* pred, const float* gt, const uint8_t* sky, const float* gray,
                                        int width, int height);

} // namespace dd
