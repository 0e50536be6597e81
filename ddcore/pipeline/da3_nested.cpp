#include "da3_nested.h"

#include <algorithm>
#include <cmath>

#include "quantile.h"
#include "tensor/error.h"

namespace dd {

// Quaternion (x, y, z, w), normalised on the fly, → rotation (pytorch3d's formula).
static void quat_to_matrix(const float* xyzw, float R[3][3]) {
    const float i = xyzw[0], j = xyzw[1], k = xyzw[2], r = xyzw[3];
    const float two_s = 2.0f / (r * r + i * i + j * j + k * k);
    R[0][0] = 1 - two_s * (j * j + k * k);
    R[0][1] = two_s * (i * j - k * r);
    R[0][2] = two_s * (i * k + j * r);
    R[1][0] = two_s * (i * j + k * r);
    R[1][1] = 1 - two_s * (i * i + k * k);
    R[1][2] = two_s * (j * k - i * r);
    R[2][0] = two_s * (i * k - j * r);
    R[2][1] = two_s * (j * k + i * r);
    R[2][2] = 1 - two_s * (i * i + j * j);
}

Da3NestedResult da3_nested_postprocess(const Da3NestedInputs& in) {
    const size_t hw = size_t(in.H) * size_t(in.W), n = hw * size_t(in.S);
    Da3NestedResult r;
    r.pred_extrinsics.resize(size_t(in.S) * 12);
    r.intrinsics.assign(size_t(in.S) * 9, 0.0f);
    for (int s = 0; s < in.S; ++s) {
        const float* p = in.cam_pose + size_t(s) * 9;
        float R[3][3];
        quat_to_matrix(p + 3, R);
        float* E = &r.pred_extrinsics[size_t(s) * 12];  // w2c = [Rᵀ | −Rᵀ t]
        for (int a = 0; a < 3; ++a) {
            for (int b = 0; b < 3; ++b) E[a * 4 + b] = R[b][a];
            E[a * 4 + 3] = -(R[0][a] * p[0] + R[1][a] * p[1] + R[2][a] * p[2]);
        }
        float* K = &r.intrinsics[size_t(s) * 9];
        K[0] = (float(in.W) / 2) / std::max(std::tan(p[8] / 2), 1e-6f);
        K[4] = (float(in.H) / 2) / std::max(std::tan(p[7] / 2), 1e-6f);
        K[2] = float(in.W) / 2;
        K[5] = float(in.H) / 2;
        K[8] = 1;
    }
    r.sky_mask.resize(n);
    std::vector<float> non_sky_metric;
    for (size_t i = 0; i < n; ++i) {
        r.sky_mask[i] = in.sky[i] >= in.sky_threshold;
        if (!r.sky_mask[i]) non_sky_metric.push_back(in.metric_depth[i]);
    }
    const size_t sky_count = n - non_sky_metric.size();
    // Metric branch's own sky step (only when both classes have more than 10 pixels), then the
    // focal-length scaling with the predicted intrinsics.
    r.metric_depth_scaled.assign(in.metric_depth, in.metric_depth + n);
    if (sky_count > 10 && non_sky_metric.size() > 10) {
        const float fill = quantile_linear(non_sky_metric, 0.99f);
        for (size_t i = 0; i < n; ++i)
            if (r.sky_mask[i]) r.metric_depth_scaled[i] = fill;
    }
    for (int s = 0; s < in.S; ++s) {
        const float f = (r.intrinsics[size_t(s) * 9] + r.intrinsics[size_t(s) * 9 + 4]) / 2 / 300.0f;
        for (size_t i = 0; i < hw; ++i) r.metric_depth_scaled[size_t(s) * hw + i] *= f;
    }
    std::vector<float> conf;
    for (size_t i = 0; i < n; ++i)
        if (!r.sky_mask[i]) conf.push_back(in.prior_conf[i]);
    if (conf.empty()) fail("every pixel of the clip is sky: no depth to align to the metric branch");
    r.median_conf = quantile_linear(conf, 0.5f);
    r.align_mask.resize(n);
    double num = 0, den = 0;
    for (size_t i = 0; i < n; ++i) {
        const bool ok = in.prior_conf[i] >= r.median_conf && !r.sky_mask[i] && r.metric_depth_scaled[i] > 1e-2f &&
                        in.prior_depth[i] > 1e-3f;
        r.align_mask[i] = ok;
        if (ok) {
            num += double(r.metric_depth_scaled[i]) * in.prior_depth[i];
            den += double(in.prior_depth[i]) * in.prior_depth[i];
        }
    }
    r.scale = float(num / std::max(den, 1e-12));
    r.extrinsics = r.pred_extrinsics;
    for (int s = 0; s < in.S; ++s)
        for (int a = 0; a < 3; ++a) r.extrinsics[size_t(s) * 12 + size_t(a) * 4 + 3] *= r.scale;
    r.depth.resize(n);
    r.depth_conf.assign(in.prior_conf, in.prior_conf + n);
    std::vector<float> non_sky_depth;
    for (size_t i = 0; i < n; ++i) {
        r.depth[i] = in.prior_depth[i] * r.scale;
        if (!r.sky_mask[i]) non_sky_depth.push_back(r.depth[i]);
    }
    r.sky_fill = std::min(quantile_linear(non_sky_depth, 0.99f), in.sky_cap);
    for (size_t i = 0; i < n; ++i)
        if (r.sky_mask[i]) {
            r.depth[i] = r.sky_fill;
            r.depth_conf[i] = 1.0f;
        }
    return r;
}

} // namespace dd
