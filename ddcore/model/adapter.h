// Geometry-Preserving Feature Adapter (model.md §5): depth encoder, cross-modal block
// (image tokens query [camera token, depth tokens] of the same timestamp) and the
// adjacency-constrained cross-view/cross-frame block, reused at every out layer.
#pragma once
#include <vector>

#include "hparams.h"
#include "layers.h"

namespace dd {

// Key images of every query image s = t·V + v: ring neighbours (v ± 1 mod V) of the same frame
// plus view v of every frame, de-duplicated and sorted. Throws if the sets differ in size.
std::vector<std::vector<int>> constrained_key_sets(int T, int V);

// sp_depth (W, H, 8, S) → depth tokens (D, P, S).
Tensor* depth_encoder_forward(const Module& m, const VitParams& vit, Tensor* sp_depth);

struct AdapterLayerOutputs { Tensor* cross_modal; Tensor* cross_view; Tensor* fused; };

// One out layer: x (D, n, S) block output, local_x its cat partner, ctx (D, n, S) =
// [cam_tok, depth tokens]. `final_norm` is the backbone's final LayerNorm.
AdapterLayerOutputs adapter_layer(const Module& adapter, const Module& final_norm, const VitParams& vit,
                                  Tensor* x, Tensor* local_x, Tensor* ctx, int T, int V, int ph, int pw);

} // namespace dd
