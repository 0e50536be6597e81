// Which element type each tensor gets for a requested output type. The same rules serve
// dd-convert and dd-quantize; they look only at the GGUF name and shape:
//   1. --keep PATTERN=TYPE overrides (glob on the GGUF name; the last matching flag wins);
//   2. otherwise F32 for 1-D tensors (norms, biases, layer scales, the scalar alpha), the
//      embeddings (cls_token, camera_token, pos_embed) and tiny tensors (< kTinyElements);
//   3. otherwise the requested type;
//   4. a K-quant whose 256-element super-block does not divide the row length ne[0] falls back
//      as llama.cpp does, to a 32-block type of about the same quality: q4_k -> q5_0,
//      q5_k -> q5_1, q6_k -> q8_0;
//   5. a block type whose block does not divide the row length ne[0] (e.g. every conv kernel:
//      its rows are kw = 1, 3 or 14 elements) falls back to F16.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "tensor/dtype.h"

namespace dd {

constexpr int64_t kTinyElements = 1024;

struct KeepRule {
    std::string pattern;  // fnmatch glob on the GGUF name, e.g. "anyview.blk.*.attn.*"
    DType type;
};
// Parses "PATTERN=TYPE"; throws dd::Error naming the argument.
KeepRule parse_keep_rule(const std::string& arg);

enum class TypeReason { Requested, Keep, OneDim, Embedding, Tiny, BlockFallback, SuperBlockFallback };
const char* type_reason_name(TypeReason r);

struct TypeChoice {
    DType type;
    TypeReason reason;
};

TypeChoice choose_type(const std::string& name, const std::vector<int64_t>& ne, DType requested,
                       const std::vector<KeepRule>& keeps);

// Parses an output type name (f32, f16, bf16, q8_0, q4_0, q4_1, q5_0, q5_1, q4_k, q5_k, q6_k);
// throws naming `what`.
DType parse_output_type(const std::string& name, const std::string& what);
// "f32|f16|bf16|q8_0|q4_0|q4_1|q5_0|q5_1|q4_k|q5_k|q6_k"
std::string output_type_list();

} // namespace dd
