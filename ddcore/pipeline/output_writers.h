// Per-view output files of dd-run: the upstream saver's encodings (pipeline.md §10) plus a
// float32 .npy depth and an S_pix colour map. All maps are row-major height x width; every
// file is written atomically (temporary name, then rename) and parent folders are created.
// Per-clip point clouds are in ply_writer.h.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/colormap.h"
#include "pipeline/image_write.h"
#include "pipeline/npy.h"
#include "pipeline/ply_writer.h"

namespace dd {

// Upstream's uint16 encoding: clip(v·scale, 0, 65534) in float32, truncated toward zero
// (numpy astype(uint16)); NaN → 0. Depth uses 100 (cm), S_pix 1000, confidence 60000.
std::vector<uint16_t> encode_scaled_u16(const float* values, size_t n, float scale);

constexpr float kDepthPngScale = 100.0f;
constexpr float kPixScalePngScale = 1000.0f;
constexpr float kConfidencePngScale = 60000.0f;

void write_depth_png(const std::string& path, const float* depth, int width, int height);        // uint16 cm
void write_depth_npy(const std::string& path, const float* depth, int width, int height);        // float32 (H, W) m
void write_depth_vis_png(const std::string& path, const float* depth, int width, int height);    // RGB, Spectral
void write_sky_mask_png(const std::string& path, const uint8_t* sky, int width, int height);     // 255 sky, 0 not
void write_pix_scale_png(const std::string& path, const float* s, int width, int height);        // uint16 ×1000
void write_pix_scale_vis_png(const std::string& path, const float* s, int width, int height);    // RGB, grey = 1
void write_confidence_png(const std::string& path, const float* c, int width, int height);       // uint16 ×60000

// One view's maps; null members are skipped (e.g. no S_pix without the pixel-scale head).
struct ViewMaps {
    int width = 0, height = 0;
    const float* depth = nullptr;       // metres (required)
    const uint8_t* sky_mask = nullptr;  // nonzero = sky
    const float* pix_scale = nullptr;   // S_pix
    const float* confidence = nullptr;  // C in [0, 1]
};

// The files written for one view, relative to the output directory.
struct ViewFiles {
    std::string depth_png, depth_npy, depth_vis, sky_mask, pix_scale, pix_scale_vis, confidence;
};

// Writes every map of `maps` under out_dir in the upstream layout, `stem` being the view's
// relative name without extension (e.g. "CAM_FRONT/frame0"):
//   depth/{stem}.png  depth/{stem}.npy  depth_vis/{stem}.png  sky_mask/{stem}.png
//   pix_scale/{stem}.png  pix_scale_vis/{stem}.png  confidence/{stem}.png
// Returns the relative paths ("" for maps not given).
ViewFiles write_view_outputs(const std::string& out_dir, const std::string& stem, const ViewMaps& maps);

} // namespace dd
