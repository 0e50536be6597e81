// Graph-building op functions. Each checks shapes (throwing dd::Error naming the tensors),
// records one node and returns it; nothing is computed until a backend runs the graph.
// Shapes are ggml-ordered (ne[0] innermost). Maps are (W, H, C, N); token rows are (C, L, B).
// Results are contiguous F32 unless the op is a view.
#pragma once
#include <cstdint>

#include "graph.h"

namespace dd {

// ---- views and copies ----------------------------------------------------------------------
Tensor* view(Tensor* x, const int64_t ne[kMaxDims], const size_t nb[kMaxDims], size_t offset_bytes);
// Same elements, new shape; a non-contiguous x is copied first.
Tensor* reshape(Tensor* x, int64_t ne0, int64_t ne1 = 1, int64_t ne2 = 1, int64_t ne3 = 1);
// Dimension i of x becomes dimension axes[i] of the result (ggml_permute semantics).
Tensor* permute(Tensor* x, int a0, int a1, int a2, int a3);
// Elements [begin, end) of dimension dim (a view).
Tensor* slice(Tensor* x, int dim, int64_t begin, int64_t end);
Tensor* cont(Tensor* x);
// A view repeating x along every dimension where x has size 1 (stride 0), e.g. a cls token
// (D, 1, 1) seen as (D, 1, S).
Tensor* expand(Tensor* x, int64_t ne0, int64_t ne1, int64_t ne2, int64_t ne3);
Tensor* concat(Tensor* a, Tensor* b, int dim);

// ---- linear algebra ------------------------------------------------------------------------
// x (K, M...) rows · w (K, N) of any dtype, + b (N) (may be null) -> (N, M...).
Tensor* linear(Tensor* x, Tensor* w, Tensor* b);
// x (W, H, Cin, N), w (kw, kh, Cin, Cout), b (Cout) or null.
Tensor* conv2d(Tensor* x, Tensor* w, Tensor* b, int stride, int pad);
Tensor* conv2d(Tensor* x, Tensor* w, Tensor* b, int stride_h, int stride_w, int pad_h, int pad_w);
// Kernel == stride == k, no padding. w (Cin, k, k, Cout): rows of Cin, row (co*k + a)*k + b.
Tensor* conv_transpose2d(Tensor* x, Tensor* w, Tensor* b, int k);
// q (D, H, Lq, B), k and v (D, H, Lk, Bk), any strides -> (D, H, Lq, B).
// groups: n_groups kv batch indices per query batch (table owned by the graph), or null (Bk == B).
Tensor* attention(Tensor* q, Tensor* k, Tensor* v, float scale, const int32_t* groups = nullptr,
                  int n_groups = 1);

// ---- normalisation and position ------------------------------------------------------------
// LayerNorm over ne[0] (biased variance); w and b (ne[0]) may be null.
Tensor* layer_norm(Tensor* x, Tensor* w, Tensor* b, float eps);
// 2-D RoPE on head vectors x (D, H, L, B): pos = int32 table (y, x) per token (2·L entries).
// First half of D is rotated with y, second with x; pairs (j, j + D/4) in each half,
// angle pos·base^(−4j/D).
Tensor* rope2d(Tensor* x, const int32_t* pos, float base);

// ---- elementwise ---------------------------------------------------------------------------
Tensor* unary(Tensor* x, UnaryOp op);
inline Tensor* gelu(Tensor* x) { return unary(x, UnaryOp::Gelu); }
inline Tensor* relu(Tensor* x) { return unary(x, UnaryOp::Relu); }
inline Tensor* silu(Tensor* x) { return unary(x, UnaryOp::Silu); }
inline Tensor* exp(Tensor* x) { return unary(x, UnaryOp::Exp); }
inline Tensor* sigmoid(Tensor* x) { return unary(x, UnaryOp::Sigmoid); }
// a ∘ b; every dimension of b equals a's or is 1 (broadcast).
Tensor* binary(Tensor* a, Tensor* b, BinaryOp op);
inline Tensor* add(Tensor* a, Tensor* b) { return binary(a, b, BinaryOp::Add); }
inline Tensor* sub(Tensor* a, Tensor* b) { return binary(a, b, BinaryOp::Sub); }
inline Tensor* mul(Tensor* a, Tensor* b) { return binary(a, b, BinaryOp::Mul); }
inline Tensor* div(Tensor* a, Tensor* b) { return binary(a, b, BinaryOp::Div); }
Tensor* affine(Tensor* x, float scale, float bias);
// silu(x[:h]) · x[h:] with h = ne[0] / 2 -> (h, ...).
Tensor* swiglu(Tensor* x);

// ---- resampling of (W, H, C, N) maps -------------------------------------------------------
// Bilinear with align_corners false (half-pixel centres) or true.
Tensor* resize_bilinear(Tensor* x, int64_t out_w, int64_t out_h, bool align_corners);
// Bicubic (A = -0.75, clamped taps, align_corners false) whose coordinate map uses the given
// scale factors, as PyTorch does for interpolate(scale_factor=...): src = (i + 0.5)/s - 0.5.
Tensor* resize_bicubic_scale(Tensor* x, int64_t out_w, int64_t out_h, double scale_w, double scale_h);

} // namespace dd
