#include "pipeline/postprocess.h"
#include "pipeline/quantile.h"

#include <algorithm>
#include <cmath>

#include "model/hparams.h"
#include "tensor/error.h"

namespace dd {

std::vector<uint8_t> sky_mask_from(const float* sky, int64_t n, float threshold) {
    std::vector<uint8_t> m(static_cast<size_t>(n));
#pragma omp parallel for schedule(static)
    for (int64_t i = 0; i < n; ++i) m[i] = sky[i] >= threshold;
    return m;
}

std::vector<uint8_t> roe_align_mask(const float* lidar, const uint8_t* sky_mask, int64_t n, float lidar_min) {
    std::vector<uint8_t> m(static_cast<size_t>(n));
#pragma omp parallel for schedule(static)
    for (int64_t i = 0; i < n; ++i) m[i] = lidar[i] > lidar_min && !sky_mask[i];
    return m;
}

float non_sky_quantile(const float* depth, const uint8_t* sky_mask, int64_t n, float q) {
    float r = 0;
    if (!quantile_linear(depth, sky_mask, n, q, &r))
        fail("sky fill: every one of the %lld pixels is sky, so there is no depth to fill it with", (long long)n);
    return r;
}

PostprocessOptions postprocess_options(const PreprocParams& pre) {
    PostprocessOptions po;
    po.sky_threshold = pre.sky_threshold;
    po.sky_cap = pre.sky_cap;
    po.lidar_min = pre.roe_lidar_min;
    po.roe.resolution = pre.roe_resolution;
    po.roe.truncation = pre.roe_truncation;
    return po;
}

NestedOutputs postprocess_nested(const NestedInputs& in, const PostprocessOptions& opt) {
    if (!in.prior_depth || !in.pix_scale || !in.sky || !in.lidar)
        fail("post-processing: missing input (%s)", !in.prior_depth ? "prior depth"
                                                    : !in.pix_scale ? "pixel scale"
                                                    : !in.sky       ? "sky map"
                                                                    : "LiDAR depth");
    if (in.n_images <= 0 || in.height <= 0 || in.width <= 0)
        fail("post-processing: bad sizes (%lld images of %dx%d)", (long long)in.n_images, in.height, in.width);
    const int64_t n = in.n_images * in.height * in.width;

    NestedOutputs out;
    out.sky_mask = sky_mask_from(in.sky, n, opt.sky_threshold);
    out.align_mask = roe_align_mask(in.lidar, out.sky_mask.data(), n, opt.lidar_min);
    // The per-pixel passes run on every core: a 4 x 6 clip has 3.4 M pixels, and on a GPU this
    // host work took 0.15 s after a 1.0 s clip. Each pixel is independent, so the results are
    // the same for any thread count.
    out.depth_corrected.resize(size_t(n));
    float* dc = out.depth_corrected.data();
#pragma omp parallel for schedule(static)
    for (int64_t i = 0; i < n; ++i) dc[i] = in.prior_depth[i] * in.pix_scale[i];

    out.roe = roe_global_scale(out.depth_corrected.data(), in.lidar, out.align_mask.data(), in.n_images, in.height,
                               in.width, opt.roe);
    const float s = out.roe.scale;
    out.depth.resize(size_t(n)), out.org_depth.resize(size_t(n));
    float *depth = out.depth.data(), *org = out.org_depth.data();
#pragma omp parallel for schedule(static)
    for (int64_t i = 0; i < n; ++i) {
        depth[i] = s * dc[i];
        org[i] = s * in.prior_depth[i];
    }

    // The fill value comes from the scaled depth before any sky pixel is overwritten.
    out.sky_depth = std::min(non_sky_quantile(out.depth.data(), out.sky_mask.data(), n, opt.sky_quantile), opt.sky_cap);
    if (in.prior_conf) out.depth_conf.resize(size_t(n));
    const uint8_t* sky = out.sky_mask.data();
    float* conf = in.prior_conf ? out.depth_conf.data() : nullptr;
    const float fill = out.sky_depth;
#pragma omp parallel for schedule(static)
    for (int64_t i = 0; i < n; ++i) {
        if (sky[i]) depth[i] = fill;
        if (conf) conf[i] = sky[i] ? 1.0f : in.prior_conf[i];
    }
    return out;
}

} // namespace dd
