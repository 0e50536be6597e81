#include "compare.h"

#include <cmath>
#include <vector>

#include "pipeline/metrics.h"
#include "tensor/error.h"

namespace ddqe {

Reference make_reference(dd::RunResult run, const dd::ClipData& clip) {
    Reference ref;
    const size_t hw = size_t(run.H) * size_t(run.W);
    for (int s = 0; s < run.T * run.V; ++s) {
        const std::vector<float> rgb01 = dd::rgb01_from_rgb8(&clip.rgb8[size_t(s) * hw * 3], hw);
        ref.gray.push_back(dd::gray_from_rgb01(rgb01.data(), hw));
    }
    ref.edge_cr = mean_edge_cr(run, ref.gray);
    ref.run = std::move(run);
    return ref;
}

double mean_edge_cr(const dd::RunResult& run, const std::vector<std::vector<float>>& gray) {
    const size_t hw = size_t(run.H) * size_t(run.W);
    double sum = 0;
    int n = 0;
    for (int s = 0; s < run.T * run.V; ++s) {
        const dd::GradientMetrics g = dd::gradient_metrics(&run.depth[size_t(s) * hw], gray[size_t(s)].data(),
                                                           &run.sky_mask[size_t(s) * hw], run.W, run.H);
        if (std::isfinite(g.edge_cr)) {
            sum += g.edge_cr;
            ++n;
        }
    }
    return n ? sum / n : NAN;
}

OutputError compare_outputs(const dd::RunResult& got, const Reference& ref) {
    const dd::RunResult& r = ref.run;
    if (got.depth.size() != r.depth.size() || got.pix_scale.size() != r.pix_scale.size())
        dd::fail("the quantized run's outputs do not have the reference run's shape");
    OutputError e;
    // Sky pixels by the reference's mask: where a variant turns ground into sky, that shows up
    // as depth error rather than being hidden.
    const auto dm = dd::depth_metrics(got.depth.data(), r.depth.data(), r.sky_mask.data(), r.depth.size());
    e.absrel = dm ? dm->absrel : NAN;
    e.delta1 = dm ? dm->delta1 : NAN;
    double sum = 0;
    for (size_t i = 0; i < r.pix_scale.size(); ++i) {
        const double d = std::fabs(double(got.pix_scale[i]) - double(r.pix_scale[i]));
        e.max_dspix = std::fmax(e.max_dspix, d);
        sum += d;
    }
    e.mean_dspix = r.pix_scale.empty() ? 0 : sum / double(r.pix_scale.size());
    // A pixel that turns into sky (or out of it) takes the sky depth: one such pixel moves AbsRel
    // more than thousands of slightly-off ones, so the flips are counted separately.
    size_t flips = 0;
    for (size_t i = 0; i < r.sky_mask.size(); ++i) flips += (got.sky_mask[i] != 0) != (r.sky_mask[i] != 0);
    e.sky_changed = r.sky_mask.empty() ? 0 : 100.0 * double(flips) / double(r.sky_mask.size());
    // s_g multiplies every pixel: a variant that moves it shifts the whole depth map by that much.
    e.scale_change = r.scale != 0 ? 100.0 * (double(got.scale) / double(r.scale) - 1.0) : NAN;
    // ... so the error is also given with that shift taken out: what is left is the change of
    // the depth map's shape (D_prior and S_pix), which no scale fit can repair.
    e.absrel_same_scale = NAN;
    if (got.scale != 0 && std::isfinite(got.scale)) {
        std::vector<float> rescaled(got.depth.size());
        const float k = r.scale / got.scale;
        for (size_t i = 0; i < rescaled.size(); ++i) rescaled[i] = got.depth[i] * k;
        const auto m = dd::depth_metrics(rescaled.data(), r.depth.data(), r.sky_mask.data(), r.depth.size());
        if (m) e.absrel_same_scale = m->absrel;
    }
    e.edge_cr = mean_edge_cr(got, ref.gray);
    e.delta_edge_cr = e.edge_cr - ref.edge_cr;
    return e;
}

} // namespace ddqe
