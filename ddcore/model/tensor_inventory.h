// Every tensor a model with given hyper-parameters has: upstream key, PyTorch shape, kind and
// the hyper-parameters that fix its shape. The converter checks a checkpoint against this list
// (missing, unexpected, wrong shape), the loader checks a GGUF file (weight_check.h), the
// random-model generator fills it, and tests compare converted files with it. Shapes follow weights.md (module definitions of the upstream code).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "model/hparams.h"

namespace dd {

enum class TensorKind {
    Linear,         // (out, in)
    Conv,           // (out, in, kh, kw)
    ConvTranspose,  // (in, out, k, k): transposed at conversion, see layout.h
    NormWeight,     // LayerNorm weight (C)
    NormBias,       // LayerNorm bias (C)
    Bias,           // Linear / conv bias (C)
    LayerScale,     // ls1 / ls2 gamma (C)
    Embedding,      // cls_token, camera_token, pos_embed: leading 1 dims dropped
    Scalar,         // 0-d parameter (pixel-scale head alpha)
};
const char* tensor_kind_name(TensorKind k);

struct TensorSpec {
    std::string key;             // bare upstream key, e.g. da3.backbone.pretrained.blocks.0.attn.qkv.weight
    std::string gguf;            // our name (tensor_names.h)
    std::vector<int64_t> shape;  // PyTorch order; empty for 0-d
    TensorKind kind;
    std::string origin;          // e.g. "drivingdepth.anyview.embed_dim = 24" (for error messages)
    int64_t numel() const;
};

// In a fixed order: any-view backbone, adapter, any-view head, pixel-scale head, camera
// encoder, camera decoder, metric backbone, metric head (parts that are not present are left out).
std::vector<TensorSpec> model_tensors(const HParams& hp);

// GGUF dimensions (ne[0] innermost) of a tensor of this kind and PyTorch shape; the layout
// is described in convert/common/layout.h.
std::vector<int64_t> gguf_ne(TensorKind kind, const std::vector<int64_t>& shape);

// "(72, 24)", "()" for 0-d.
std::string shape_string(const std::vector<int64_t>& shape);

} // namespace dd
