// Post-processing of the nested network outputs (model.md §9.3–9.4, pipeline.md §8.5 and §9):
// sky mask, ROE fit mask and global scale, metric depth, sky fill.
#pragma once
#include <cstdint>
#include <vector>

#include "pipeline/roe.h"

namespace dd {

struct PostprocessOptions {
    float sky_threshold = 0.3f;   // sky where metric sky >= this
    float sky_quantile = 0.99f;   // sky depth = min(quantile of non-sky depth, sky_cap)
    float sky_cap = 400.0f;
    float lidar_min = 0.2f;       // ROE fits LiDAR > this (metres) outside the sky
    RoeOptions roe;
};

struct PreprocParams;
// The options a model's GGUF asks for (sky threshold and cap, ROE's LiDAR floor, resolution
// and truncation).
PostprocessOptions postprocess_options(const PreprocParams& pre);

// sky_mask[i] = sky[i] >= threshold (1 = sky).
std::vector<uint8_t> sky_mask_from(const float* sky, int64_t n, float threshold);

// ROE fit mask: lidar > lidar_min and not sky.
std::vector<uint8_t> roe_align_mask(const float* lidar, const uint8_t* sky_mask, int64_t n, float lidar_min);

// torch.quantile(values, q) with linear interpolation over the exact set of non-sky depths
// (upstream subsamples 100 000 of them at random when there are more), in O(n) by selection.
// Fails when every pixel is sky.
float non_sky_quantile(const float* depth, const uint8_t* sky_mask, int64_t n, float q);

struct NestedInputs {
    const float* prior_depth = nullptr;  // D_prior (relative), n_images x height x width
    const float* pix_scale = nullptr;    // S_pix
    const float* prior_conf = nullptr;   // DualDPT confidence; may be null (then no depth_conf)
    const float* sky = nullptr;          // metric-branch sky map
    const float* lidar = nullptr;        // raw LiDAR depth per image, 0 = no return
    int64_t n_images = 0;
    int height = 0, width = 0;
};

struct NestedOutputs {
    std::vector<float> depth_corrected;  // D_c = D_prior · S_pix
    std::vector<float> depth;            // s_g · D_c, sky filled
    std::vector<float> org_depth;        // s_g · D_prior
    std::vector<float> depth_conf;       // prior confidence, 1 in the sky
    std::vector<uint8_t> sky_mask;       // 1 = sky
    std::vector<uint8_t> align_mask;     // ROE fit mask
    RoeFit roe;                          // roe.scale = s_g
    float sky_depth = 0;                 // value written into sky pixels
};

// The whole nested combination for one clip (B = 1). Errors (dd::Error): missing inputs, no
// usable LiDAR sample for ROE (see roe_global_scale), every pixel sky.
NestedOutputs postprocess_nested(const NestedInputs& in, const PostprocessOptions& options = {});

} // namespace dd
