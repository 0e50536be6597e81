#include "layers.h"

#include <cmath>

#include "tensor/error.h"

namespace dd {

static Tensor* as_matrix(Tensor* w) {
    // 1×1 conv weights (1, 1, in, out) are plain matrices (in, out) in memory.
    if (w->ne[0] == 1 && w->ne[1] == 1 && w->ne[2] > 1) return reshape(w, w->ne[2], w->ne[3]);
    return w;
}

Tensor* linear(const Module& m, Tensor* x) { return linear(x, as_matrix(m.weight()), m.bias()); }

Tensor* layer_norm(const Module& m, Tensor* x, float eps) { return layer_norm(x, m.weight(), m.bias(), eps); }

Tensor* conv2d(const Module& m, Tensor* x, int stride, int pad) { return conv2d(x, m.weight(), m.bias(), stride, pad); }

Tensor* layer_scale(const Module& m, Tensor* x) { return mul(x, m.w("gamma")); }

Tensor* split_heads(Tensor* rows, int64_t channel_offset, int heads, int64_t head_dim) {
    const int64_t ne[kMaxDims] = {head_dim, heads, rows->ne[1], rows->ne[2]};
    const size_t nb[kMaxDims] = {rows->nb[0], rows->nb[0] * size_t(head_dim), rows->nb[1], rows->nb[2]};
    return view(rows, ne, nb, size_t(channel_offset) * rows->nb[0]);
}

Tensor* merge_heads(Tensor* x) { return reshape(x, x->ne[0] * x->ne[1], x->ne[2], x->ne[3]); }

Tensor* attention_core(Tensor* q, Tensor* k, Tensor* v, const AttnSettings& s) {
    if (s.qk_norm) {
        q = layer_norm((*s.qk_norm)["q_norm"], q, 1e-5f);
        k = layer_norm((*s.qk_norm)["k_norm"], k, 1e-5f);
    }
    if (s.q_pos) {
        q = rope2d(q, s.q_pos, s.rope_base);
        k = rope2d(k, s.k_pos ? s.k_pos : s.q_pos, s.rope_base);
    }
    const float scale = float(1.0 / std::sqrt(double(q->ne[0])));
    return merge_heads(attention(q, k, v, scale, s.groups, s.n_groups));
}

Tensor* swiglu_ffn(const Module& m, Tensor* x) { return linear(m["w3"], swiglu(linear(m["w12"], x))); }

Tensor* gelu_mlp(const Module& m, Tensor* x) { return linear(m["fc2"], gelu(linear(m["fc1"], x))); }

std::vector<int32_t> rope_positions(int ph, int pw, bool global) {
    std::vector<int32_t> pos = {0, 0};
    for (int r = 0; r < ph; ++r)
        for (int c = 0; c < pw; ++c) {
            pos.push_back(global ? 1 : r + 1);
            pos.push_back(global ? 1 : c + 1);
        }
    return pos;
}

std::vector<int32_t> repeat_positions(const std::vector<int32_t>& pos, int images) {
    std::vector<int32_t> out;
    out.reserve(pos.size() * size_t(images));
    for (int i = 0; i < images; ++i) out.insert(out.end(), pos.begin(), pos.end());
    return out;
}

} // namespace dd
