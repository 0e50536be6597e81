// Built-in hyper-parameters of the real models (model.md §2, weights.md), for checkpoints that
// come without a usable config (the official HF file) and for full-size random models.
//   da3nested-giant-large     official DA3 nested: ViT-G any-view + camera encoder/decoder +
//                             DualDPT, ViT-L metric + DPT with sky head (sky cap 200)
//   drivingdepth-giant-large  DrivingDepth: the same plus the feature adapter and the
//                             pixel-scale head, without the camera decoder (sky cap 400)
#pragma once
#include <string>
#include <vector>

#include "model/hparams.h"

namespace dd {

std::vector<std::string> preset_names();
// Throws dd::Error listing the known presets if `name` is not one.
HParams preset_hparams(const std::string& name);
bool is_preset(const std::string& name);

} // namespace dd
