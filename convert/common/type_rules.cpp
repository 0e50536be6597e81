#include "type_rules.h"

#include <fnmatch.h>

#include "tensor/error.h"

namespace dd {

namespace {

const DType kOutputTypes[] = {DType::F32,  DType::F16,  DType::BF16, DType::Q8_0,
                              DType::Q4_0, DType::Q4_1, DType::Q5_0, DType::Q5_1,
                              DType::Q4_K, DType::Q5_K, DType::Q6_K};

// llama.cpp's choice for rows a K-quant super-block does not fit: the 32-block type of similar
// bits per weight (q4_k 4.5 -> q5_0 5.5, q5_k 5.5 -> q5_1 6, q6_k 6.56 -> q8_0 8.5).
bool super_block_fallback(DType t, DType* out) {
    switch (t) {
    case DType::Q4_K: *out = DType::Q5_0; return true;
    case DType::Q5_K: *out = DType::Q5_1; return true;
    case DType::Q6_K: *out = DType::Q8_0; return true;
    default: return false;
    }
}

bool ends_with(const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

bool is_embedding(const std::string& name) {
    return ends_with(name, "cls_token") || ends_with(name, "camera_token") || ends_with(name, "pos_embed");
}

} // namespace

std::string output_type_list() {
    std::string r;
    for (DType t : kOutputTypes) r += (r.empty() ? "" : "|") + std::string(dtype_name(t));
    return r;
}

DType parse_output_type(const std::string& name, const std::string& what) {
    DType t;
    if (dtype_from_name(name, &t))
        for (DType o : kOutputTypes)
            if (o == t) return t;
    fail("%s: unknown output type '%s' (expected one of %s)", what.c_str(), name.c_str(), output_type_list().c_str());
}

KeepRule parse_keep_rule(const std::string& arg) {
    const size_t eq = arg.rfind('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == arg.size())
        fail("--keep '%s': expected PATTERN=TYPE, e.g. 'anyview.blk.*.attn.*=f16'", arg.c_str());
    return {arg.substr(0, eq), parse_output_type(arg.substr(eq + 1), "--keep '" + arg + "'")};
}

const char* type_reason_name(TypeReason r) {
    switch (r) {
    case TypeReason::Requested: return "requested type";
    case TypeReason::Keep: return "--keep";
    case TypeReason::OneDim: return "1-D (norm, bias, scale)";
    case TypeReason::Embedding: return "embedding";
    case TypeReason::Tiny: return "tiny (< 1024 elements)";
    case TypeReason::BlockFallback: return "row not a multiple of the block: f16";
    case TypeReason::SuperBlockFallback: return "row not a multiple of 256: q5_0 / q5_1 / q8_0";
    }
    return "?";
}

TypeChoice choose_type(const std::string& name, const std::vector<int64_t>& ne, DType requested,
                       const std::vector<KeepRule>& keeps) {
    int64_t numel = 1;
    for (int64_t d : ne) numel *= d;
    TypeChoice c{requested, TypeReason::Requested};
    const KeepRule* keep = nullptr;
    for (const KeepRule& k : keeps)
        if (fnmatch(k.pattern.c_str(), name.c_str(), 0) == 0) keep = &k;
    if (keep) c = {keep->type, TypeReason::Keep};
    else if (ne.size() <= 1) c = {DType::F32, TypeReason::OneDim};
    else if (is_embedding(name)) c = {DType::F32, TypeReason::Embedding};
    else if (numel < kTinyElements) c = {DType::F32, TypeReason::Tiny};
    DType smaller;
    if (ne[0] % dtype_traits(c.type).block_size != 0 && super_block_fallback(c.type, &smaller))
        c = {smaller, TypeReason::SuperBlockFallback};
    if (ne[0] % dtype_traits(c.type).block_size != 0) c = {DType::F16, TypeReason::BlockFallback};
    return c;
}

} // namespace dd
