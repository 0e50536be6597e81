#include "pipeline/eval_protocol.h"

#include <algorithm>

#include "pipeline/roe.h"
#include "tensor/error.h"

namespace dd {

const char* align_mode_name(AlignMode m) {
    switch (m) {
        case AlignMode::Clip: return "clip";
        case AlignMode::View: return "view";
        default: return "none";
    }
}

bool align_mode_from_name(const std::string& name, AlignMode* out) {
    if (name == "none") *out = AlignMode::None;
    else if (name == "clip") *out = AlignMode::Clip;
    else if (name == "view") *out = AlignMode::View;
    else return false;
    return true;
}

namespace {
bool fit_pixel(float p, float g, bool sky, float cap) { return g > 0 && p > 0 && !sky && (cap <= 0 || g < cap); }
} // namespace

ScaleFit fit_eval_scale(const std::vector<EvalView>& group, const EvalOptions& o) {
    ScaleFit fit;
    if (o.align == AlignMode::None) return fit;
    std::vector<float> x, y;
    for (const EvalView& v : group)
        for (size_t i = 0; i < v.n; ++i)
            if (fit_pixel(v.pred[i], v.gt[i], v.sky && v.sky[i], o.cap)) x.push_back(v.pred[i]), y.push_back(v.gt[i]);
    fit.n_fit = int64_t(x.size());
    if (x.empty()) return fit;
    const std::vector<float> w(x.size(), 1.0f);
    const RoeFit r = truncated_l1_scale(x.data(), y.data(), w.data(), int64_t(x.size()), o.truncation);
    fit.scale = r.scale;
    return fit;
}

EvalArrays prepare_eval_view(const EvalView& v, double scale, const EvalOptions& o) {
    EvalArrays a;
    const float s = float(scale);
    a.pred_aligned.resize(v.n);
    for (size_t i = 0; i < v.n; ++i) a.pred_aligned[i] = scale == 1.0 ? v.pred[i] : s * v.pred[i];
    a.pred_capped = a.pred_aligned;
    a.gt_capped.assign(v.gt, v.gt + v.n);
    if (o.cap > 0)
        for (size_t i = 0; i < v.n; ++i) {
            a.pred_capped[i] = std::min(a.pred_capped[i], o.cap);
            if (!(a.gt_capped[i] < o.cap)) a.gt_capped[i] = 0;
        }
    return a;
}

} // namespace dd
