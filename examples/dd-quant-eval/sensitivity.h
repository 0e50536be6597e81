// --sensitivity: which parts of the network can take fewer bits. Tensor groups are quantized
// one at a time to the lowest type given (everything else f32), ranked by the error they add,
// and a mixed recipe is proposed for a size budget: everything at the low type, then the
// groups that hurt most per byte saved raised to the high type while the model still fits.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "evaluate.h"
#include "tensor/gguf.h"
#include "variants.h"

namespace ddqe {

struct TensorGroup {
    std::string name;     // "anyview.blk.3.attn", "adapter", ...
    std::string pattern;  // glob on GGUF names
};

// The groups present in the model whose tensors the low type actually changes: each any-view
// block's attention and MLP, each head, the adapter, the camera encoder (and decoder), and the
// metric branch's backbone.
std::vector<TensorGroup> tensor_groups(const dd::GgufFile& model, dd::DType low);

struct Proposal {
    bool fits = false;          // false: even everything at the low type exceeds the budget
    std::vector<RecipeRule> rules;
    ModelSize size;
    uint64_t file_bytes = 0;          // predicted
    std::vector<std::string> raised;  // groups at the high type, in the order chosen
};

// groups_ranked: the sensitivity rows (variant.rules[0].pattern is the group's), most harmful
// first. budget_bytes bounds the predicted file size.
Proposal propose_recipe(const dd::GgufFile& model, const std::vector<EvalRow>& groups_ranked, dd::DType low,
                        dd::DType high, uint64_t budget_bytes);

} // namespace ddqe
