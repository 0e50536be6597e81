// dd-eval's scoring protocol on top of the upstream metrics: optional ROE alignment of the
// prediction to the ground truth (one scale per clip — the multi-view protocol — or per view —
// the mono protocol) and a depth cap.
//
//   1. fit pixels: g > 0, p > 0, not sky, and g < cap (cap > 0);
//   2. scale s = the truncated-L1 fit of pred to gt over the group's fit pixels
//      (roe.h truncated_l1_scale, weight 1, truncation 1 m by default: the ROE objective, here on
//      every fit pixel at full resolution instead of ROE's 128x128 resize); s = 1 for "none";
//   3. aligned prediction p' = s·p (float32);
//   4. depth metrics on p'' = min(p', cap) against g with g ≥ cap treated as "no data";
//      gradient metrics on p' (uncapped: the cap is a range rule for depth errors).
// cap ≤ 0 disables the cap; with align none and no cap the numbers are upstream's exactly.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace dd {

enum class AlignMode { None, Clip, View };
const char* align_mode_name(AlignMode m);
bool align_mode_from_name(const std::string& name, AlignMode* out);

struct EvalOptions {
    AlignMode align = AlignMode::None;
    float cap = 80.0f;         // metres; <= 0: no cap
    float truncation = 1.0f;   // metres, the fit's per-pixel loss cap
};

// One view's inputs (height·width each; sky may be null).
struct EvalView {
    const float* pred = nullptr;
    const float* gt = nullptr;
    const uint8_t* sky = nullptr;
    size_t n = 0;
};

struct ScaleFit {
    double scale = 1.0;   // 1 when nothing was fitted
    int64_t n_fit = 0;    // fit pixels used (0: no fit pixel, scale left at 1)
};

// Step 1–2 over a group of views (a clip, or a single view).
ScaleFit fit_eval_scale(const std::vector<EvalView>& group, const EvalOptions& options);

// Steps 3–4 for one view: the prediction for the gradient metrics (p') and the capped prediction
// and ground truth for the depth metrics.
struct EvalArrays {
    std::vector<float> pred_aligned, pred_capped, gt_capped;
};
EvalArrays prepare_eval_view(const EvalView& view, double scale, const EvalOptions& options);

} // namespace dd
