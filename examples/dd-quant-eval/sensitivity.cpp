#include "sensitivity.h"

#include <fnmatch.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "type_rules.h"

namespace ddqe {

namespace {

bool group_changes(const dd::GgufFile& model, const std::string& pattern, dd::DType low) {
    for (const dd::GgufTensor& t : model.tensors()) {
        if (fnmatch(pattern.c_str(), t.name.c_str(), 0) != 0) continue;
        const std::vector<int64_t> ne(t.ne, t.ne + t.n_dims);
        if (t.type != dd::DType::I32 && dd::choose_type(t.name, ne, low, {}).type != t.type) return true;
    }
    return false;
}

} // namespace

std::vector<TensorGroup> tensor_groups(const dd::GgufFile& model, dd::DType low) {
    std::set<int> blocks;
    for (const dd::GgufTensor& t : model.tensors()) {
        int n = -1;
        if (std::sscanf(t.name.c_str(), "anyview.blk.%d.", &n) == 1) blocks.insert(n);
    }
    std::vector<TensorGroup> all;
    for (int n : blocks) {
        const std::string b = "anyview.blk." + std::to_string(n);
        all.push_back({b + ".attn", b + ".attn.*"});
        all.push_back({b + ".mlp", b + ".mlp.*"});
    }
    for (const char* g : {"anyview_head", "metric_head", "pixscale_head", "adapter", "cam_enc", "cam_dec"})
        all.push_back({g, std::string(g) + ".*"});
    all.push_back({"metric", "metric.*"});  // the metric branch's ViT
    std::vector<TensorGroup> kept;
    for (const TensorGroup& g : all)
        if (group_changes(model, g.pattern, low)) kept.push_back(g);
    return kept;
}

Proposal propose_recipe(const dd::GgufFile& model, const std::vector<EvalRow>& groups_ranked, dd::DType low,
                        dd::DType high, uint64_t budget_bytes) {
    Proposal p;
    Variant v;
    v.kind = VariantKind::Proposed;
    v.rules = {{"*", low}};
    p.size = model_size(model, v);
    p.file_bytes = predicted_file_bytes(model, p.size);
    p.fits = p.file_bytes <= budget_bytes;
    if (p.fits) {
        // Error removed per byte spent: the group's added AbsRel over the bytes raising it costs.
        struct Candidate {
            const EvalRow* row;
            double gain;
        };
        std::vector<Candidate> cands;
        for (const EvalRow& g : groups_ranked) {
            Variant up = v;
            up.rules.push_back({g.variant.rules[0].pattern, high});
            const ModelSize s = model_size(model, up);
            const double extra = double(s.bytes) - double(p.size.bytes);
            const double err = std::isfinite(g.error.absrel) ? g.error.absrel : 0;
            if (extra > 0 && err > 0) cands.push_back({&g, err / extra});
        }
        std::stable_sort(cands.begin(), cands.end(), [](const Candidate& a, const Candidate& b) { return a.gain > b.gain; });
        for (const Candidate& c : cands) {
            Variant up = v;
            up.rules.push_back({c.row->variant.rules[0].pattern, high});
            const ModelSize s = model_size(model, up);
            if (predicted_file_bytes(model, s) > budget_bytes) continue;
            v = up;
            p.size = s;
            p.file_bytes = predicted_file_bytes(model, s);
            p.raised.push_back(c.row->variant.label);
        }
    }
    p.rules = v.rules;
    return p;
}

} // namespace ddqe
