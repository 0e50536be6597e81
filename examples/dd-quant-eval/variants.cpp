#include "variants.h"

#include <fnmatch.h>

#include <fstream>
#include <sstream>

#include "tensor/error.h"
#include "tensor_stream.h"
#include "type_rules.h"

namespace ddqe {

const char* variant_kind_name(VariantKind k) {
    switch (k) {
    case VariantKind::Type: return "type";
    case VariantKind::Recipe: return "recipe";
    case VariantKind::Group: return "group";
    case VariantKind::Proposed: return "proposed";
    }
    return "?";
}

dd::DType Variant::requested(const std::string& name) const {
    if (kind == VariantKind::Type) return type;
    dd::DType t = dd::DType::F32;
    for (const RecipeRule& r : rules)
        if (fnmatch(r.pattern.c_str(), name.c_str(), 0) == 0) t = r.type;
    return t;
}

Variant type_variant(dd::DType t) {
    Variant v;
    v.kind = VariantKind::Type;
    v.label = dd::dtype_name(t);
    v.type = t;
    return v;
}

std::vector<RecipeRule> load_recipe(const std::string& path) {
    std::ifstream in(path);
    if (!in) dd::fail("%s: cannot open the recipe file", path.c_str());
    std::vector<RecipeRule> rules;
    std::string line;
    for (int n = 1; std::getline(in, line); ++n) {
        const size_t hash = line.find('#');
        if (hash != std::string::npos) line.resize(hash);
        std::istringstream ss(line);
        std::string pattern, type, extra;
        if (!(ss >> pattern)) continue;
        if (!(ss >> type) || (ss >> extra))
            dd::fail("%s:%d: expected 'PATTERN TYPE' (e.g. 'anyview.blk.*.mlp.* q4_k'), got '%s'", path.c_str(), n,
                     line.c_str());
        const std::string where = path + ":" + std::to_string(n);
        rules.push_back({pattern, dd::parse_output_type(type, where)});
    }
    if (rules.empty()) dd::fail("%s: the recipe has no 'PATTERN TYPE' lines", path.c_str());
    return rules;
}

std::string recipe_text(const std::vector<RecipeRule>& rules) {
    std::string s;
    for (const RecipeRule& r : rules) s += r.pattern + " " + dd::dtype_name(r.type) + "\n";
    return s;
}

namespace {

void add(ModelSize* s, dd::DType type, int64_t params, uint64_t bytes, uint32_t align) {
    s->params += params;
    s->bytes += bytes;
    s->aligned_bytes += (bytes + align - 1) / align * align;
    if (dd::dtype_traits(type).quantized) {
        s->quantized_params += params;
        s->quantized_bytes += bytes;
    }
}

} // namespace

ModelSize model_size(const dd::GgufFile& model, const Variant& v) {
    ModelSize s;
    for (const dd::GgufTensor& t : model.tensors()) {
        const std::vector<int64_t> ne(t.ne, t.ne + t.n_dims);
        dd::DType type = t.type;  // i32 index tensors are copied as they are
        if (t.type != dd::DType::I32) type = dd::choose_type(t.name, ne, v.requested(t.name), {}).type;
        add(&s, type, t.n_elements, dd::tensor_bytes(type, ne), model.alignment());
    }
    return s;
}

ModelSize stored_size(const dd::GgufFile& model) {
    ModelSize s;
    for (const dd::GgufTensor& t : model.tensors()) add(&s, t.type, t.n_elements, t.nbytes, model.alignment());
    return s;
}

uint64_t predicted_file_bytes(const dd::GgufFile& model, const ModelSize& s) {
    return model.data_offset() + s.aligned_bytes;
}

std::vector<dd::DType> parse_type_list(const std::string& list) {
    std::vector<dd::DType> types;
    std::stringstream ss(list);
    std::string item;
    while (std::getline(ss, item, ','))
        if (!item.empty()) types.push_back(dd::parse_output_type(item, "--types"));
    if (types.empty()) dd::fail("--types: expected a comma-separated list of types, e.g. f16,q8_0,q4_k");
    return types;
}

double type_bits(dd::DType t) {
    const dd::DTypeTraits& tr = dd::dtype_traits(t);
    return 8.0 * double(tr.block_bytes) / double(tr.block_size);
}

} // namespace ddqe
