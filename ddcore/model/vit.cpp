#include "vit.h"

#include "precomputed.h"
#include "tensor/error.h"

namespace dd {

Tensor* interpolated_pos_embed(const Module& m, const VitParams& p, int ph, int pw) {
    Tensor* pe = m.w("pos_embed");  // (D, 1 + G·G)
    const int64_t D = pe->ne[0], G = p.pos_grid;
    if (pe->ne[1] != 1 + G * G)
        fail("tensor '%spos_embed' has %lld positions, expected %lld", m.prefix().c_str(), (long long)pe->ne[1],
             (long long)(1 + G * G));
    Tensor* grid = reshape(cont(permute(slice(pe, 1, 1, 1 + G * G), 1, 0, 2, 3)), G, G, D, 1);
    const double sx = (pw + double(p.interp_offset)) / double(G), sy = (ph + double(p.interp_offset)) / double(G);
    Tensor* rs = resize_bicubic_scale(grid, pw, ph, sx, sy);                   // (pw, ph, D, 1)
    Tensor* rows = cont(permute(reshape(rs, int64_t(pw) * ph, D), 1, 0, 2, 3));  // (D, P)
    return concat(slice(pe, 1, 0, 1), rows, 1);
}

namespace {

struct BlockContext {
    const VitParams& p;
    int ph, pw, S;
    const int32_t* local_pos;   // one image: 1 + P entries
    const int32_t* global_pos;  // all S images concatenated
};

Tensor* vit_attention(const Module& m, const BlockContext& c, Tensor* h, int index, bool global) {
    const VitParams& p = c.p;
    const int64_t D = p.embed_dim, hd = p.head_dim(), n = h->ne[1];
    if (global) h = reshape(h, D, n * c.S, 1);  // one sequence over all images
    Tensor* qkv = linear(m["qkv"], h);
    AttnSettings s;
    if (p.qknorm_start >= 0 && index >= p.qknorm_start) s.qk_norm = &m;
    if (p.rope_start >= 0 && index >= p.rope_start) {
        s.q_pos = global ? c.global_pos : c.local_pos;
        s.rope_base = p.rope_base;
    }
    Tensor* o = attention_core(split_heads(qkv, 0, p.heads, hd), split_heads(qkv, D, p.heads, hd),
                               split_heads(qkv, 2 * D, p.heads, hd), s);
    o = linear(m["proj"], o);
    return global ? reshape(o, D, n, c.S) : o;
}

Tensor* vit_block(const Module& m, const BlockContext& c, Tensor* x, int index, bool global) {
    const VitParams& p = c.p;
    x = add(x, layer_scale(m["ls1"], vit_attention(m["attn"], c, layer_norm(m["norm1"], x, p.block_eps), index, global)));
    Tensor* h = layer_norm(m["norm2"], x, p.block_eps);
    Tensor* f = p.swiglu ? swiglu_ffn(m["mlp"], h) : gelu_mlp(m["mlp"], h);
    return add(x, layer_scale(m["ls2"], f));
}

} // namespace

VitOutputs vit_forward(const Module& m, const VitParams& p, Tensor* images, Tensor* cam_tok) {
    Graph& g = m.graph();
    const int64_t W = images->ne[0], H = images->ne[1], S = images->ne[3], D = p.embed_dim;
    if (W % p.patch || H % p.patch)
        fail("image size %lldx%lld is not a multiple of the patch size %d", (long long)W, (long long)H, p.patch);
    const int ph = int(H / p.patch), pw = int(W / p.patch), P = ph * pw, n = P + 1;

    // Patch embedding → (D, P, S) token rows, cls in front, + positional embedding.
    Tensor* patches = conv2d(m["patch_embed"]["proj"], images, p.patch, 0);  // (pw, ph, D, S)
    patches = cont(permute(reshape(patches, P, D, S), 1, 0, 2, 3));           // (D, P, S)
    Tensor* cls = expand(reshape(m.w("cls_token"), D, 1, 1), D, 1, S, 1);
    VitOutputs out;
    const int64_t pe_ne[kMaxDims] = {D, n, 1, 1};
    Tensor* pos = m.weights().table(pos_embed_table_name(m.prefix(), ph, pw), pe_ne);
    if (!pos) pos = interpolated_pos_embed(m, p, ph, pw);
    Tensor* x = add(concat(cls, patches, 1), pos);
    out.tokens_in = x;

    const std::vector<int32_t> local = rope_positions(ph, pw, false);
    BlockContext c{p, ph, pw, int(S), g.own_table(local),
                   g.own_table(repeat_positions(rope_positions(ph, pw, true), int(S)))};
    Tensor* local_x = x;
    for (int i = 0; i < p.depth; ++i) {
        if (i == p.alt_start && p.alt_start >= 0) {
            if (!cam_tok) fail("the any-view backbone needs camera tokens at block %d", i);
            x = concat(reshape(cam_tok, D, 1, S), slice(x, 1, 1, n), 1);
            local_x = x;  // upstream overwrites token 0 in place, so local_x sees it too (§3.6)
        }
        const bool global = p.alt_start >= 0 && i >= p.alt_start && i % 2 == 1;
        x = vit_block(m["blk"][i], c, x, i, global);
        out.block_out.push_back(x);
        for (int k = 0; k < 4; ++k) {
            if (p.out_layers[size_t(k)] != i) continue;
            Tensor* normed = layer_norm(m["norm"], x, p.final_eps);
            Tensor* full = p.cat_token ? concat(local_x, normed, 0) : normed;
            out.feats.push_back(slice(full, 1, 1, n));
            out.cam_feats.push_back(p.cat_token ? slice(concat(local_x, x, 0), 1, 0, 1) : slice(x, 1, 0, 1));
            out.out_x.push_back(x);
            out.out_local.push_back(local_x);
        }
        if (!global) local_x = x;
    }
    return out;
}

} // namespace dd
