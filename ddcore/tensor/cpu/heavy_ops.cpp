// Node runners that hand over to the raw GEMM, convolution and attention kernels.
#include "../error.h"
#include "kernels.h"
#include "node_ops.h"

namespace dd::cpu {

static const float* bias_of(const Tensor* t) { return t->src[2] ? t->src[2]->f32() : nullptr; }

void run_linear(Tensor* t, const Epilogue* epi) {
    const Tensor* x = t->src[0];
    const Tensor* w = t->src[1];
    // ops.cpp guarantees uniformly strided rows for x.
    matmul(x->nrows(), w->ne[1], w->ne[0], x->f32(), int64_t(x->nb[1] / sizeof(float)), w->data, w->type,
           bias_of(t), t->f32(), t->ne[0], epi);
}

void run_conv2d(Tensor* t, const Epilogue* epi) {
    const Tensor* x = t->src[0];
    const Tensor* w = t->src[1];
    Conv2dShape s{x->ne[3], x->ne[2], x->ne[1], x->ne[0], w->ne[3], w->ne[1], w->ne[0],
                  t->ip[0], t->ip[1], t->ip[2], t->ip[3]};
    conv2d(s, x->f32(), w->data, w->type, bias_of(t), t->f32(), epi);
}

void run_conv_transpose2d(Tensor* t) {
    const Tensor* x = t->src[0];
    const Tensor* w = t->src[1];
    conv_transpose2d_kxk(x->ne[3], x->ne[2], x->ne[1], x->ne[0], w->ne[3], t->ip[0], x->f32(), w->data, w->type,
                         bias_of(t), t->f32());
}

static AttnView attn_view(const Tensor* x) {
    // Graph layout (D, H, L, B) -> kernel view (batch, heads, tokens) strides in elements.
    return AttnView{x->f32(), int64_t(x->nb[3] / sizeof(float)), int64_t(x->nb[1] / sizeof(float)),
                    int64_t(x->nb[2] / sizeof(float))};
}

void run_attention(Tensor* t) {
    const Tensor* q = t->src[0];
    const Tensor* k = t->src[1];
    AttentionArgs a;
    a.batch = q->ne[3];
    a.heads = q->ne[1];
    a.lq = q->ne[2];
    a.dim = q->ne[0];
    a.q = attn_view(q);
    a.k = attn_view(k);
    a.v = attn_view(t->src[2]);
    a.lk = k->ne[2];
    a.groups = t->table;
    a.n_groups = t->ip[0];
    a.scale = t->fp[0];
    a.out = t->f32();
    a.o_s_batch = t->ne[0] * t->ne[1] * t->ne[2];
    a.o_s_head = t->ne[0];
    a.o_s_tok = t->ne[0] * t->ne[1];
    attention(a);
}

} // namespace dd::cpu
