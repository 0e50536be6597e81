#include "precomputed.h"

#include "tensor/backend.h"
#include "tensor/gguf.h"
#include "vit.h"

namespace dd {

std::string pos_embed_table_name(const std::string& prefix, int ph, int pw) {
    return prefix + "pos_embed@" + std::to_string(ph) + "x" + std::to_string(pw);
}

PrecomputedTables precompute_tables(const GgufFile& f, const HParams& hp) {
    PrecomputedTables t;
    const std::pair<const char*, const VitParams*> branches[] = {{"anyview.", &hp.anyview}, {"metric.", &hp.metric}};
    for (const auto& [prefix, p] : branches) {
        if (!p->embed_dim || !f.find_tensor(std::string(prefix) + "pos_embed")) continue;
        const int ph = hp.pre.image_h / p->patch, pw = hp.pre.image_w / p->patch;
        Graph g;
        GraphWeights w(g, f);
        Tensor* pe = interpolated_pos_embed(Module(w, prefix), *p, ph, pw);
        g.output(pe);
        auto be = make_backend("cpu", 1);
        be->compute(g);
        std::vector<float> v(size_t(pe->nelements()));
        be->read(pe, v.data());
        t.values[pos_embed_table_name(prefix, ph, pw)] = std::move(v);
    }
    return t;
}

} // namespace dd
