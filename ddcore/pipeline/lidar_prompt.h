// Multi-resolution LiDAR prompt (pipeline.md §6, upstream `packed_sparse_depths`): the 8-channel
// input of the adapter's depth encoder and of the pixel-scale head.
#pragma once
#include <cstdint>
#include <vector>

namespace dd {

constexpr int kPromptLevels = 4;
constexpr int kPromptChannels = 2 * kPromptLevels;  // [d0, d1, d2, d3, m0, m1, m2, m3]

// sparse: frames·views maps of height x width, frame-major (image s = t·views + v), camera-z
// metres, 0 = no LiDAR return. Per frame the depths are divided by the mean of that frame's
// valid (> 0) depths over all its views; level l = 1..3 is the masked nearest resize to
// (height >> l, width >> l) brought back by bilinear upsampling (align_corners = False).
// out: (S, 8, height, width) row-major (ggml order (W, H, 8, S)), S = frames·views.
// A frame without any LiDAR point cannot be normalised: dd::Error naming the frame.
void build_lidar_prompt(const float* sparse, int frames, int views, int height, int width, float* out);
std::vector<float> build_lidar_prompt(const float* sparse, int frames, int views, int height, int width);

// PyTorch F.interpolate(mode="bilinear", align_corners=False) of one map, in float32 with
// PyTorch's weight computation and evaluation order.
void bilinear_resize(const float* in, int in_h, int in_w, float* out, int out_h, int out_w);

} // namespace dd
