// CameraEnc (model.md §4): extrinsics + intrinsics → one camera token per image.
#pragma once
#include <vector>

#include "hparams.h"
#include "layers.h"

namespace dd {

// 9 values per image [t_c2w (3), quaternion xyzw of R_c2w (4), fov_h, fov_w], computed in
// float32 exactly as the reference does. w2c: S row-major 4×4; K: S row-major 3×3.
std::vector<float> pose_encoding(const std::vector<float>& w2c, const std::vector<float>& K, int S, int H, int W);

// pose (9, S) → camera tokens (dim_out, S).
Tensor* cam_enc_forward(const Module& m, const CamEncParams& p, Tensor* pose);

} // namespace dd
