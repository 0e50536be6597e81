// DinoV2 backbone (model.md §3): patch embedding, interpolated positional embedding,
// pre-norm blocks with LayerScale, local/global alternation, QK-norm, 2-D RoPE, camera token,
// and the out-layer features. One code path for ViT-G (any-view) and ViT-L (metric).
#pragma once
#include <functional>
#include <vector>

#include "hparams.h"
#include "layers.h"

namespace dd {

struct VitOutputs {
    Tensor* tokens_in = nullptr;           // (D, n, S) entering block 0
    std::vector<Tensor*> block_out;        // (D, n, S) after every block
    std::vector<Tensor*> feats;            // per out layer: (D or 2D, P, S), token 0 dropped
    std::vector<Tensor*> cam_feats;        // per out layer: token 0 of the same concat (2D, 1, S)
    std::vector<Tensor*> out_x, out_local; // per out layer: block output and latest local output
};

// images: (W, H, 3, S) normalised. cam_tok: (D, S) or null (keep cls / learned camera token).
VitOutputs vit_forward(const Module& m, const VitParams& p, Tensor* images, Tensor* cam_tok);

// The pos_embed grid resampled to ph × pw with the scale-factor bicubic map (§3.2), with the
// cls entry in front: (D, 1 + ph·pw).
Tensor* interpolated_pos_embed(const Module& m, const VitParams& p, int ph, int pw);

} // namespace dd
