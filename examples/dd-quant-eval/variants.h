// What dd-quant-eval compares: a variant is one way of typing the model's tensors — a single
// output type (as dd-quantize TYPE), a recipe file, one tensor group at a low type
// (--sensitivity) or the proposed mix. Every variant goes through the converter's type rules.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "tensor/dtype.h"
#include "tensor/gguf.h"

namespace ddqe {

// One recipe line: tensors whose GGUF name matches the glob `pattern` are requested as `type`.
struct RecipeRule {
    std::string pattern;
    dd::DType type;
};

enum class VariantKind { Type, Recipe, Group, Proposed };
const char* variant_kind_name(VariantKind k);  // "type", "recipe", "group", "proposed"

struct Variant {
    VariantKind kind = VariantKind::Type;
    std::string label;               // "q8_0", "recipe:mix.txt", "anyview.blk.3.attn", "proposed"
    dd::DType type = dd::DType::F32; // kind Type
    std::vector<RecipeRule> rules;   // other kinds: the last matching rule wins; no match: f32
    // The type requested for a tensor, before the converter's rules (which keep norms, biases,
    // embeddings and tiny tensors f32 and let rows that do not fit fall back).
    dd::DType requested(const std::string& name) const;
};

Variant type_variant(dd::DType t);

// Reads a recipe: one `PATTERN TYPE` per line, '#' starts a comment, blank lines are skipped.
// Throws dd::Error naming the file and line.
std::vector<RecipeRule> load_recipe(const std::string& path);
// The recipe as text in the same format (for the proposed mix).
std::string recipe_text(const std::vector<RecipeRule>& rules);

// Tensor bytes and parameters of the model typed as `v` (computed, nothing written).
struct ModelSize {
    int64_t params = 0, quantized_params = 0;  // quantized: stored in a block type
    uint64_t bytes = 0, quantized_bytes = 0;
    uint64_t aligned_bytes = 0;  // bytes with each tensor padded to the file's alignment
    double bpw() const { return params ? 8.0 * double(bytes) / double(params) : 0; }
    double bpw_quantized() const { return quantized_params ? 8.0 * double(quantized_bytes) / double(quantized_params) : 0; }
};
ModelSize model_size(const dd::GgufFile& model, const Variant& v);
// The size of the GGUF file the variant writes: the model's header (metadata and tensor infos
// do not depend on the types, but for drivingdepth.file_type's few bytes) + the aligned data.
uint64_t predicted_file_bytes(const dd::GgufFile& model, const ModelSize& s);
// The same for a file as it is stored.
ModelSize stored_size(const dd::GgufFile& model);

// Parses "f16,q8_0,q4_k"; throws naming the bad entry.
std::vector<dd::DType> parse_type_list(const std::string& list);
// Bits per weight of a type's own storage (8.5 for q8_0, 4.5 for q4_k).
double type_bits(dd::DType t);

} // namespace ddqe
