// RawClip → ClipData: the model's inputs (pipeline.md §2–5). Images are area-resized and
// ImageNet-normalised, intrinsics scaled per axis, poses turned into world→camera and
// clip-normalised, LiDAR projected (or per-view depth maps resized) into W × H depth maps.
#pragma once
#include <array>
#include <cstddef>
#include <vector>

#include "pipeline/clip.h"
#include "pipeline/geometry.h"

namespace dd {

// Everything at once. Bad input (sizes, non-finite numbers, singular or non-rigid poses, a frame
// with LiDAR that lands in no view, LiDAR for some frames only) is a dd::Error naming the image
// or frame and the field.
ClipData preprocess_clip(const RawClip& clip, int W, int H, const std::array<float, 3>& mean,
                         const std::array<float, 3>& std, float min_depth, float max_depth);

// ---- the steps, for tests and tools ----------------------------------------------------------

// (u8 / 255 − mean) / std in float32, HWC uint8 → CHW float.
void normalize_image(const unsigned char* rgb, int W, int H, const std::array<float, 3>& mean,
                     const std::array<float, 3>& std, float* chw);

// Row 0 (fx, skew, cx) × W/w, row 1 (fy, cy) × H/h, float32, no half-pixel shift (§3).
std::array<float, 9> scale_intrinsics(const std::array<float, 9>& K, int w, int h, int W, int H);

// World→camera: the pose itself, or the general 4×4 inverse of a camera→world pose (float32).
Mat4 world_to_camera(const Mat4& pose, PoseConvention convention);

// §4.3 on S world→camera matrices (S·16 floats): re-expressed in image 0's camera frame, camera
// centres' distances, lower median m (torch.median), translations / max(m, 0.1). float32.
std::vector<float> normalize_extrinsics(const std::vector<float>& w2c, int S);

// §5: points (3·n floats, sensor frame) → camera frame with sensor_to_camera (applied in double,
// stored to float32), keep min_depth < z < max_depth, project with K (double), truncate the pixel
// coordinates toward zero, keep 0 <= u < W, 0 <= v < H; the nearest z wins. depth: H·W,
// zero-initialised by the caller (0 = no point). Returns the number of points written.
size_t project_points(const float* xyz, size_t n, const Mat4d& sensor_to_camera, const std::array<float, 9>& K,
                      int W, int H, float min_depth, float max_depth, float* depth);

// A sparse depth map of w × h → W × H. Rule: every valid source pixel (min_depth < d < max_depth)
// lands in the target pixel that contains its centre, (⌊(x + ½)·W/w⌋, ⌊(y + ½)·H/h⌋), and the
// smallest depth wins — what §5 does to a LiDAR point at that pixel centre, so shrinking keeps
// the nearest return and enlarging never invents returns. Equal sizes: the valid values as they are.
void resize_sparse_depth(const float* src, int w, int h, float* dst, int W, int H, float min_depth, float max_depth);

} // namespace dd
