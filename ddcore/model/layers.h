// Building blocks shared by the networks: one function per upstream nn.Module.
#pragma once
#include <vector>

#include "tensor/ops.h"
#include "weights.h"

namespace dd {

// nn.Linear over the rows of x; a 1×1 conv weight (1, 1, in, out) is accepted too.
Tensor* linear(const Module& m, Tensor* x);
// nn.LayerNorm(weight, bias).
Tensor* layer_norm(const Module& m, Tensor* x, float eps);
// nn.Conv2d with its weight's kernel size.
Tensor* conv2d(const Module& m, Tensor* x, int stride, int pad);
// LayerScale: x ⊙ gamma.
Tensor* layer_scale(const Module& m, Tensor* x);

// Token rows (C, L, B) split into head vectors (hd, heads, L, B), as views.
Tensor* split_heads(Tensor* rows, int64_t channel_offset, int heads, int64_t head_dim);
// (hd, heads, L, B) back to rows (hd·heads, L, B).
Tensor* merge_heads(Tensor* x);

// Attention core used by every transformer block: q, k, v head views, optional QK-norm
// (LayerNorm over the head vector, eps 1e-5) and 2-D RoPE, softmax(q kᵀ/√hd) v, merged rows.
struct AttnSettings {
    const Module* qk_norm = nullptr;      // module holding q_norm.*, k_norm.*; null: none
    const int32_t* q_pos = nullptr;       // RoPE positions for q and k tokens; null: no RoPE
    const int32_t* k_pos = nullptr;
    float rope_base = 100.0f;
    const int32_t* groups = nullptr;      // grouped keys (see ops.h attention)
    int n_groups = 1;
};
Tensor* attention_core(Tensor* q, Tensor* k, Tensor* v, const AttnSettings& s);

// FFNs: SwiGLU (w12 → silu(gate)·up → w3) and GELU MLP (fc1 → gelu → fc2).
Tensor* swiglu_ffn(const Module& m, Tensor* x);
Tensor* gelu_mlp(const Module& m, Tensor* x);

// RoPE position tables (y, x per token) for an image of ph × pw patches plus token 0:
// local: token 0 at (0,0), patch (r, c) at (r+1, c+1); global ("no diff"): every patch (1,1).
std::vector<int32_t> rope_positions(int ph, int pw, bool global);
// The same table repeated for `images` images one after another.
std::vector<int32_t> repeat_positions(const std::vector<int32_t>& pos, int images);

} // namespace dd
