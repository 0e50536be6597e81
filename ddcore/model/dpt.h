// DPT-family heads (model.md §6–8): the shared trunk (token norm, projects, resize layers,
// layer_rn, top-down fusion with residual conv units, output_conv1) and the three finishes:
// DualDPT (depth + confidence), metric DPT (depth + sky), pixel-scale head (S_pix + C).
#pragma once
#include <vector>

#include "hparams.h"
#include "layers.h"

namespace dd {

struct HeadInput {
    std::vector<Tensor*> feats;  // 4 × (C_in, P, S) patch tokens
    int ph = 0, pw = 0;          // patch grid
    int H = 0, W = 0;            // output (image) size
    Tensor* prompt = nullptr;    // (W, H, prompt_channels, S) for the pixel-scale head
};

struct DualDptOutputs { Tensor* depth; Tensor* conf; };            // (W, H, 1, S) each
struct MetricDptOutputs { Tensor* depth; Tensor* sky; };           // depth null unless asked
struct PixScaleOutputs { Tensor* logits; Tensor* scale; Tensor* conf; };

DualDptOutputs dualdpt_forward(const Module& m, const DptParams& p, const HeadInput& in);
MetricDptOutputs metric_dpt_forward(const Module& m, const DptParams& p, const HeadInput& in, bool want_depth);
PixScaleOutputs pixscale_forward(const Module& m, const DptParams& p, const HeadInput& in);

// The UV sin/cos embedding of §6.1 for a C-channel h × w map of an image with aspect W/H,
// as (w, h, C) values.
std::vector<float> uv_embedding(int C, int w, int h, double aspect);

} // namespace dd
