#include "adapter.h"

#include <algorithm>
#include <set>

#include "tensor/error.h"

namespace dd {

std::vector<std::vector<int>> constrained_key_sets(int T, int V) {
    if (T < 1 || V < 1) fail("a clip needs at least one frame and one view (got %d x %d)", T, V);
    std::vector<std::vector<int>> sets;
    for (int t = 0; t < T; ++t)
        for (int v = 0; v < V; ++v) {
            std::set<int> keys = {t * V + (v + V - 1) % V, t * V + v, t * V + (v + 1) % V};
            for (int t2 = 0; t2 < T; ++t2) keys.insert(t2 * V + v);
            sets.emplace_back(keys.begin(), keys.end());
            if (sets.back().size() != sets.front().size())
                fail("constrained attention: image %d has %zu key images but image 0 has %zu", t * V + v,
                     sets.back().size(), sets.front().size());
        }
    return sets;
}

Tensor* depth_encoder_forward(const Module& m, const VitParams& vit, Tensor* sp_depth) {
    Tensor* y = relu(conv2d(m["0"], sp_depth, 1, 1));
    y = relu(conv2d(m["2"], y, 1, 1));
    y = relu(conv2d(m["4"], y, 1, 1));
    y = conv2d(m["6"]["proj"], y, vit.patch, 0);  // (pw, ph, D, S)
    const int64_t P = y->ne[0] * y->ne[1], D = y->ne[2], S = y->ne[3];
    return cont(permute(reshape(y, P, D, S), 1, 0, 2, 3));
}

namespace {

Tensor* ffn_residual(const Module& b, Tensor* y, float eps) {
    return add(y, layer_scale(b["ls2"], swiglu_ffn(b["mlp"], layer_norm(b["norm2"], y, eps))));
}

// cross_attn_blocks_v2[0]: per frame, the V images' tokens query the V images' contexts.
Tensor* cross_modal_block(const Module& b, const VitParams& vit, Tensor* x, Tensor* ctx, int T, int V,
                          const int32_t* pos) {
    const int64_t D = x->ne[0], n = x->ne[1], S = x->ne[2], hd = vit.head_dim();
    const float eps = 1e-6f;
    Tensor* q_in = reshape(x, D, n * V, T);
    Tensor* c_in = reshape(ctx, D, n * V, T);
    const Module a = b["attn"];
    Tensor* q = linear(a["q"], layer_norm(b["norm1"], q_in, eps));
    Tensor* kv = linear(a["kv"], layer_norm(b["norm_ctx"], c_in, eps));
    AttnSettings s;
    s.qk_norm = &a;
    s.q_pos = pos;
    s.rope_base = vit.rope_base;
    Tensor* o = attention_core(split_heads(q, 0, vit.heads, hd), split_heads(kv, 0, vit.heads, hd),
                               split_heads(kv, D, vit.heads, hd), s);
    Tensor* y = add(q_in, layer_scale(b["ls1"], linear(a["proj"], o)));
    return reshape(ffn_residual(b, y, eps), D, n, S);
}

// cross_attn_blocks_v2[1]: each image attends to its key images; k/v projected once per image
// and gathered through the group table (no duplicated projection, no dense mask).
Tensor* cross_view_block(const Module& b, const VitParams& vit, Tensor* c1, int T, int V, const int32_t* pos) {
    Graph& g = *c1->graph;
    const int64_t D = c1->ne[0], hd = vit.head_dim();
    const float eps = 1e-5f;  // this block class uses the framework default
    const auto sets = constrained_key_sets(T, V);
    std::vector<int32_t> table;
    for (const auto& keys : sets) table.insert(table.end(), keys.begin(), keys.end());
    const Module a = b["attn"];
    Tensor* z = layer_norm(b["norm1"], c1, eps);
    Tensor* q = linear(a["q_proj"], z);
    Tensor* kv = linear(a["kv_proj"], z);
    AttnSettings s;
    s.qk_norm = &a;
    s.q_pos = pos;
    s.rope_base = vit.rope_base;
    s.groups = g.own_table(table);
    s.n_groups = int(sets.front().size());
    Tensor* o = attention_core(split_heads(q, 0, vit.heads, hd), split_heads(kv, 0, vit.heads, hd),
                               split_heads(kv, D, vit.heads, hd), s);
    Tensor* y = add(c1, layer_scale(b["ls1"], linear(a["proj"], o)));
    return ffn_residual(b, y, eps);
}

} // namespace

AdapterLayerOutputs adapter_layer(const Module& adapter, const Module& final_norm, const VitParams& vit,
                                  Tensor* x, Tensor* local_x, Tensor* ctx, int T, int V, int ph, int pw) {
    Graph& g = *x->graph;
    const int64_t n = x->ne[1];
    const std::vector<int32_t> local = rope_positions(ph, pw, false);  // the adapter always uses local positions
    Tensor* c1 = cross_modal_block(adapter["xmodal"], vit, x, ctx, T, V, g.own_table(repeat_positions(local, V)));
    Tensor* c2 = cross_view_block(adapter["xview"], vit, c1, T, V, g.own_table(local));
    Tensor* fused = slice(concat(local_x, layer_norm(final_norm, c2, vit.final_eps), 0), 1, 1, n);
    return {c1, c2, fused};
}

} // namespace dd
