// The official DA3 nested post-processing (model.md §9.6), for models or clips without the
// DrivingDepth adapter/LiDAR: predicted cameras from CameraDec, metric depth scaled by the
// predicted focal length / 300, least-squares alignment of the any-view depth to it on a
// confidence-median mask, sky fill capped at 200.
#pragma once
#include <vector>

namespace dd {

struct Da3NestedInputs {
    int S = 0, H = 0, W = 0;
    const float* prior_depth;   // S·H·W any-view depth
    const float* prior_conf;    // S·H·W confidence
    const float* metric_depth;  // S·H·W metric branch depth (raw)
    const float* sky;           // S·H·W metric sky map
    const float* cam_pose;      // S·9 CameraDec pose encodings
    float sky_threshold = 0.3f, sky_cap = 200.0f;
};

struct Da3NestedResult {
    std::vector<float> pred_extrinsics;  // S·12 predicted w2c (3×4)
    std::vector<float> extrinsics;       // the same with the translation × scale
    std::vector<float> intrinsics;  // S·9 predicted K
    std::vector<float> metric_depth_scaled;
    float median_conf = 0, scale = 0, sky_fill = 0;
    std::vector<unsigned char> align_mask, sky_mask;
    std::vector<float> depth, depth_conf;  // final, sky filled
};

Da3NestedResult da3_nested_postprocess(const Da3NestedInputs& in);

} // namespace dd
