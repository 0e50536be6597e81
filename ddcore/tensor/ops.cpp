#include "ops.h"

#include <cstring>

#include "error.h"

namespace dd {

static Tensor* node(Tensor* like, Op op, const int64_t ne[kMaxDims]) {
    return like->graph->new_node(op, DType::F32, ne);
}

static void require_f32(const Tensor* t, const char* op) {
    if (t->type != DType::F32)
        fail("%s: tensor '%s' has type %s, expected f32", op, t->name.c_str(), dtype_name(t->type));
}

static void require_same_graph(const Tensor* a, const Tensor* b) {
    if (a->graph != b->graph) fail("tensors '%s' and '%s' belong to different graphs", a->name.c_str(), b->name.c_str());
}

// ---- views and copies ----------------------------------------------------------------------

Tensor* view(Tensor* x, const int64_t ne[kMaxDims], const size_t nb[kMaxDims], size_t offset) {
    Tensor* root = x->view_src ? x->view_src : x;
    size_t base = x->view_src ? x->view_offset : 0;
    Tensor* v = x->graph->new_node(Op::View, x->type, ne);
    for (int i = 0; i < kMaxDims; ++i) v->nb[i] = nb[i];
    v->src[0] = x;
    v->view_src = root;
    v->view_offset = base + offset;
    // The last byte a view touches must lie inside its root's storage.
    size_t last = v->view_offset + dtype_traits(x->type).block_bytes;
    for (int i = 0; i < kMaxDims; ++i) last += size_t(ne[i] - 1) * nb[i];
    if (last > root->nbytes()) fail("view of '%s' reaches past its end", x->name.c_str());
    return v;
}

Tensor* cont(Tensor* x) {
    Tensor* y = node(x, Op::Cont, x->ne);
    require_f32(x, "cont");
    y->src[0] = x;
    return y;
}

Tensor* expand(Tensor* x, int64_t ne0, int64_t ne1, int64_t ne2, int64_t ne3) {
    const int64_t ne[kMaxDims] = {ne0, ne1, ne2, ne3};
    size_t nb[kMaxDims];
    for (int i = 0; i < kMaxDims; ++i) {
        if (x->ne[i] != ne[i] && x->ne[i] != 1)
            fail("expand: '%s' %s cannot be repeated to %lld in dimension %d", x->name.c_str(), x->shape_str().c_str(),
                 (long long)ne[i], i);
        nb[i] = x->ne[i] == 1 && ne[i] != 1 ? 0 : x->nb[i];
    }
    return view(x, ne, nb, 0);
}

Tensor* reshape(Tensor* x, int64_t ne0, int64_t ne1, int64_t ne2, int64_t ne3) {
    const int64_t ne[kMaxDims] = {ne0, ne1, ne2, ne3};
    if (ne0 * ne1 * ne2 * ne3 != x->nelements())
        fail("reshape of '%s' %s to %lld elements", x->name.c_str(), x->shape_str().c_str(),
             (long long)(ne0 * ne1 * ne2 * ne3));
    if (!x->is_contiguous()) x = cont(x);
    size_t nb[kMaxDims];
    packed_strides(x->type, ne, nb);
    return view(x, ne, nb, 0);
}

Tensor* permute(Tensor* x, int a0, int a1, int a2, int a3) {
    const int ax[kMaxDims] = {a0, a1, a2, a3};
    int seen = 0;
    for (int a : ax) {
        if (a < 0 || a >= kMaxDims || (seen & (1 << a))) fail("permute: axes must be a permutation of 0..3");
        seen |= 1 << a;
    }
    int64_t ne[kMaxDims];
    size_t nb[kMaxDims];
    for (int i = 0; i < kMaxDims; ++i) {
        ne[ax[i]] = x->ne[i];
        nb[ax[i]] = x->nb[i];
    }
    return view(x, ne, nb, 0);
}

Tensor* slice(Tensor* x, int dim, int64_t begin, int64_t end) {
    if (dim < 0 || dim >= kMaxDims || begin < 0 || end > x->ne[dim] || begin >= end)
        fail("slice [%lld, %lld) of dim %d of '%s' %s is out of range", (long long)begin, (long long)end, dim,
             x->name.c_str(), x->shape_str().c_str());
    if (dim == 0 && dtype_traits(x->type).block_size != 1) fail("slice: cannot split blocks of '%s'", x->name.c_str());
    int64_t ne[kMaxDims];
    std::memcpy(ne, x->ne, sizeof ne);
    ne[dim] = end - begin;
    return view(x, ne, x->nb, size_t(begin) * x->nb[dim]);
}

Tensor* concat(Tensor* a, Tensor* b, int dim) {
    require_same_graph(a, b);
    require_f32(a, "concat");
    require_f32(b, "concat");
    if (dim < 0 || dim >= kMaxDims) fail("concat: bad dimension %d", dim);
    int64_t ne[kMaxDims];
    for (int i = 0; i < kMaxDims; ++i) {
        if (i != dim && a->ne[i] != b->ne[i])
            fail("concat along %d: '%s' %s and '%s' %s differ in dimension %d", dim, a->name.c_str(),
                 a->shape_str().c_str(), b->name.c_str(), b->shape_str().c_str(), i);
        ne[i] = i == dim ? a->ne[i] + b->ne[i] : a->ne[i];
    }
    Tensor* y = node(a, Op::Concat, ne);
    y->src[0] = a;
    y->src[1] = b;
    y->ip[0] = dim;
    return y;
}

// ---- linear algebra ------------------------------------------------------------------------

Tensor* linear(Tensor* x, Tensor* w, Tensor* b) {
    require_same_graph(x, w);
    require_f32(x, "linear");
    if (w->ne[2] != 1 || w->ne[3] != 1 || !w->is_contiguous())
        fail("linear: weight '%s' %s must be a packed 2-D matrix", w->name.c_str(), w->shape_str().c_str());
    if (x->ne[0] != w->ne[0])
        fail("linear: input '%s' %s has %lld features, weight '%s' %s expects %lld", x->name.c_str(),
             x->shape_str().c_str(), (long long)x->ne[0], w->name.c_str(), w->shape_str().c_str(),
             (long long)w->ne[0]);
    if (b && (b->nelements() != w->ne[1] || b->type != DType::F32))
        fail("linear: bias '%s' %s does not match weight '%s' (%lld outputs)", b->name.c_str(),
             b->shape_str().c_str(), w->name.c_str(), (long long)w->ne[1]);
    // The kernel walks rows with one stride: make the row dimensions uniform if they are not.
    if (!x->rows_contiguous() || x->nb[2] != x->nb[1] * size_t(x->ne[1]) || x->nb[3] != x->nb[2] * size_t(x->ne[2]))
        x = cont(x);
    const int64_t ne[kMaxDims] = {w->ne[1], x->ne[1], x->ne[2], x->ne[3]};
    Tensor* y = node(x, Op::Linear, ne);
    y->src[0] = x;
    y->src[1] = w;
    y->src[2] = b;
    return y;
}

Tensor* conv2d(Tensor* x, Tensor* w, Tensor* b, int stride_h, int stride_w, int pad_h, int pad_w) {
    require_same_graph(x, w);
    require_f32(x, "conv2d");
    if (x->ne[2] != w->ne[2])
        fail("conv2d: input '%s' %s has %lld channels, weight '%s' %s expects %lld", x->name.c_str(),
             x->shape_str().c_str(), (long long)x->ne[2], w->name.c_str(), w->shape_str().c_str(),
             (long long)w->ne[2]);
    if (!w->is_contiguous()) fail("conv2d: weight '%s' must be packed", w->name.c_str());
    if (b && (b->nelements() != w->ne[3] || b->type != DType::F32))
        fail("conv2d: bias '%s' does not match weight '%s'", b->name.c_str(), w->name.c_str());
    if (stride_h < 1 || stride_w < 1 || pad_h < 0 || pad_w < 0) fail("conv2d: bad stride or padding");
    const int64_t oh = (x->ne[1] + 2 * pad_h - w->ne[1]) / stride_h + 1;
    const int64_t ow = (x->ne[0] + 2 * pad_w - w->ne[0]) / stride_w + 1;
    if (oh < 1 || ow < 1) fail("conv2d: input '%s' %s is smaller than the kernel", x->name.c_str(), x->shape_str().c_str());
    if (!x->is_contiguous()) x = cont(x);
    const int64_t ne[kMaxDims] = {ow, oh, w->ne[3], x->ne[3]};
    Tensor* y = node(x, Op::Conv2d, ne);
    y->src[0] = x;
    y->src[1] = w;
    y->src[2] = b;
    y->ip[0] = stride_h;
    y->ip[1] = stride_w;
    y->ip[2] = pad_h;
    y->ip[3] = pad_w;
    return y;
}

Tensor* conv2d(Tensor* x, Tensor* w, Tensor* b, int stride, int pad) {
    return conv2d(x, w, b, stride, stride, pad, pad);
}

Tensor* conv_transpose2d(Tensor* x, Tensor* w, Tensor* b, int k) {
    require_same_graph(x, w);
    require_f32(x, "conv_transpose2d");
    if (w->ne[0] != x->ne[2] || w->ne[1] != k || w->ne[2] != k || !w->is_contiguous())
        fail("conv_transpose2d: weight '%s' %s does not match input '%s' %s with kernel %d", w->name.c_str(),
             w->shape_str().c_str(), x->name.c_str(), x->shape_str().c_str(), k);
    if (b && (b->nelements() != w->ne[3] || b->type != DType::F32))
        fail("conv_transpose2d: bias '%s' does not match weight '%s'", b->name.c_str(), w->name.c_str());
    if (!x->is_contiguous()) x = cont(x);
    const int64_t ne[kMaxDims] = {x->ne[0] * k, x->ne[1] * k, w->ne[3], x->ne[3]};
    Tensor* y = node(x, Op::ConvT2d, ne);
    y->src[0] = x;
    y->src[1] = w;
    y->src[2] = b;
    y->ip[0] = k;
    return y;
}

Tensor* attention(Tensor* q, Tensor* k, Tensor* v, float scale, const int32_t* groups, int n_groups) {
    require_same_graph(q, k);
    require_same_graph(q, v);
    for (Tensor* t : {q, k, v}) {
        require_f32(t, "attention");
        if (!t->rows_contiguous()) fail("attention: head vectors of '%s' must be contiguous", t->name.c_str());
    }
    if (k->ne[0] != q->ne[0] || v->ne[0] != q->ne[0] || k->ne[1] != q->ne[1] || v->ne[1] != q->ne[1])
        fail("attention: q '%s' %s, k '%s' %s and v '%s' %s disagree on head size or head count",
             q->name.c_str(), q->shape_str().c_str(), k->name.c_str(), k->shape_str().c_str(), v->name.c_str(),
             v->shape_str().c_str());
    if (k->ne[2] != v->ne[2] || k->ne[3] != v->ne[3]) fail("attention: k and v shapes differ");
    if (!groups && k->ne[3] != q->ne[3]) fail("attention: q and k batch sizes differ");
    if (groups) {
        if (n_groups < 1) fail("attention: n_groups must be positive");
        for (int64_t i = 0; i < q->ne[3] * n_groups; ++i)
            if (groups[i] < 0 || groups[i] >= k->ne[3])
                fail("attention: group table entry %lld = %d is not a kv batch (0..%lld)", (long long)i, groups[i],
                     (long long)(k->ne[3] - 1));
    }
    Tensor* y = node(q, Op::Attention, q->ne);
    y->src[0] = q;
    y->src[1] = k;
    y->src[2] = v;
    y->fp[0] = scale;
    y->table = groups;
    y->ip[0] = groups ? n_groups : 1;
    return y;
}

// ---- normalisation and position ------------------------------------------------------------

Tensor* layer_norm(Tensor* x, Tensor* w, Tensor* b, float eps) {
    require_f32(x, "layer_norm");
    for (Tensor* p : {w, b})
        if (p && (p->nelements() != x->ne[0] || p->type != DType::F32 || !p->is_contiguous()))
            fail("layer_norm: parameter '%s' %s does not match input '%s' %s", p->name.c_str(),
                 p->shape_str().c_str(), x->name.c_str(), x->shape_str().c_str());
    if (!x->rows_contiguous()) x = cont(x);
    Tensor* y = node(x, Op::LayerNorm, x->ne);
    y->src[0] = x;
    y->src[1] = w;
    y->src[2] = b;
    y->fp[0] = eps;
    return y;
}

Tensor* rope2d(Tensor* x, const int32_t* pos, float base) {
    require_f32(x, "rope2d");
    if (x->ne[0] % 4 != 0) fail("rope2d: head size %lld of '%s' is not a multiple of 4", (long long)x->ne[0], x->name.c_str());
    if (!x->rows_contiguous()) x = cont(x);
    Tensor* y = node(x, Op::Rope2d, x->ne);
    y->src[0] = x;
    y->table = pos;
    y->fp[0] = base;
    return y;
}

// ---- elementwise ---------------------------------------------------------------------------

Tensor* unary(Tensor* x, UnaryOp op) {
    require_f32(x, "unary");
    Tensor* y = node(x, Op::Unary, x->ne);
    y->src[0] = x;
    y->ip[0] = int32_t(op);
    return y;
}

Tensor* binary(Tensor* a, Tensor* b, BinaryOp op) {
    require_same_graph(a, b);
    require_f32(a, "binary");
    require_f32(b, "binary");
    for (int i = 0; i < kMaxDims; ++i)
        if (b->ne[i] != a->ne[i] && b->ne[i] != 1)
            fail("elementwise op: '%s' %s cannot be broadcast to '%s' %s", b->name.c_str(), b->shape_str().c_str(),
                 a->name.c_str(), a->shape_str().c_str());
    Tensor* y = node(a, Op::Binary, a->ne);
    y->src[0] = a;
    y->src[1] = b;
    y->ip[0] = int32_t(op);
    return y;
}

Tensor* affine(Tensor* x, float scale, float bias) {
    require_f32(x, "affine");
    Tensor* y = node(x, Op::Affine, x->ne);
    y->src[0] = x;
    y->fp[0] = scale;
    y->fp[1] = bias;
    return y;
}

Tensor* swiglu(Tensor* x) {
    require_f32(x, "swiglu");
    if (x->ne[0] % 2 != 0) fail("swiglu: '%s' has an odd feature count %lld", x->name.c_str(), (long long)x->ne[0]);
    const int64_t ne[kMaxDims] = {x->ne[0] / 2, x->ne[1], x->ne[2], x->ne[3]};
    Tensor* y = node(x, Op::SwiGlu, ne);
    y->src[0] = x;
    return y;
}

// ---- resampling ----------------------------------------------------------------------------

static Tensor* resize(Tensor* x, int64_t ow, int64_t oh, ResizeMode mode, double sw, double sh) {
    require_f32(x, "resize");
    if (ow < 1 || oh < 1) fail("resize of '%s' to %lldx%lld", x->name.c_str(), (long long)ow, (long long)oh);
    if (!x->is_contiguous()) x = cont(x);
    const int64_t ne[kMaxDims] = {ow, oh, x->ne[2], x->ne[3]};
    Tensor* y = node(x, Op::Resize, ne);
    y->src[0] = x;
    y->ip[0] = int32_t(mode);
    // PyTorch maps coordinates with float(1/scale); keep exactly that value.
    y->fp[0] = sw > 0 ? float(1.0 / sw) : 0.0f;
    y->fp[1] = sh > 0 ? float(1.0 / sh) : 0.0f;
    return y;
}

Tensor* resize_bilinear(Tensor* x, int64_t out_w, int64_t out_h, bool align_corners) {
    return resize(x, out_w, out_h, align_corners ? ResizeMode::BilinearAlignCorners : ResizeMode::Bilinear, 0, 0);
}

Tensor* resize_bicubic_scale(Tensor* x, int64_t out_w, int64_t out_h, double scale_w, double scale_h) {
    if (scale_w <= 0 || scale_h <= 0) fail("resize_bicubic_scale: scale factors must be positive");
    return resize(x, out_w, out_h, ResizeMode::BicubicScale, scale_w, scale_h);
}

} // namespace dd
