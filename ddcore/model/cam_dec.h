// CameraDec (official DA3 only, model.md §9.6): the last out-layer camera token → a pose
// encoding [t (3), quaternion xyzw (4), fov_h, fov_w] per image.
#pragma once
#include "hparams.h"
#include "layers.h"

namespace dd {

// cam_feat (2D, 1, S) → (9, S).
Tensor* cam_dec_forward(const Module& m, Tensor* cam_feat);

} // namespace dd
