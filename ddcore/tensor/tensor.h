// A tensor is a node of a lazy graph: its shape, strides, the op that produces it and its
// sources. Dimensions are ggml-ordered: ne[0] is the innermost (contiguous) dimension, so a
// PyTorch (B, L, C) activation is ne = {C, L, B, 1}. Strides nb[] are in bytes.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

#include "dtype.h"

namespace dd {

class Graph;

constexpr int kMaxDims = 4;

enum class Op : uint8_t {
    Leaf,       // data supplied from outside the graph (weights, inputs, constants)
    View,       // strided window onto src[0]'s storage; no compute
    Cont,       // contiguous copy of a (possibly strided) src[0]
    Linear,     // y = x·Wᵀ + b over rows of x
    Conv2d,     // NCHW conv, PyTorch weight layout
    ConvT2d,    // conv-transpose with kernel == stride
    Attention,  // softmax(q kᵀ s) v, optional grouped keys
    LayerNorm,  // over ne[0], optional affine
    Rope2d,     // 2-D rotary embedding on head vectors
    Unary,      // elementwise f(x)
    Binary,     // elementwise a ∘ b with b broadcast
    Affine,     // x·scale + bias (scalars)
    SwiGlu,     // silu(x[:h]) · x[h:] over ne[0]
    Concat,     // along one dimension
    Resize,     // bilinear / bicubic resampling of (W, H, C, N) maps
};

enum class UnaryOp : int32_t { Gelu, Relu, Silu, Exp, ExpP1, Sigmoid };
enum class BinaryOp : int32_t { Add, Sub, Mul, Div };
enum class ResizeMode : int32_t { Bilinear, BilinearAlignCorners, BicubicScale };

struct Tensor {
    DType type = DType::F32;
    int64_t ne[kMaxDims] = {1, 1, 1, 1};
    size_t nb[kMaxDims] = {0, 0, 0, 0};

    Op op = Op::Leaf;
    Tensor* src[3] = {nullptr, nullptr, nullptr};
    int32_t ip[8] = {0, 0, 0, 0, 0, 0, 0, 0};   // integer op parameters
    float fp[4] = {0, 0, 0, 0};                  // float op parameters
    const int32_t* table = nullptr;              // op lookup table (owned by the graph)

    // Where the bytes live once the graph is allocated. Leaves point at host memory they were
    // given (weights inside the mmapped GGUF, graph-owned constants); other nodes are placed
    // by the planner. Views alias view_src at view_offset.
    void* data = nullptr;
    Tensor* view_src = nullptr;
    size_t view_offset = 0;
    // A leaf whose bytes the graph owns (Graph::input, Graph::constant): callers refill it
    // between computes, so device backends upload it every time; other leaves (weights) once.
    bool graph_owned = false;

    Graph* graph = nullptr;
    int id = -1;
    int stage = 0;             // index into Graph::stages(), for per-stage timing
    bool is_output = false;
    std::string name;

    int64_t nelements() const { return ne[0] * ne[1] * ne[2] * ne[3]; }
    int64_t nrows() const { return ne[1] * ne[2] * ne[3]; }
    size_t nbytes() const;             // bytes of the contiguous layout of this shape
    bool is_contiguous() const;        // nb matches the packed layout
    bool rows_contiguous() const;      // ne[0] elements packed (nb[0] == element size)
    int n_dims() const;                // highest dimension with ne > 1, at least 1
    std::string shape_str() const;     // "[C, L, B, 1]" innermost first
    float* f32() const { return static_cast<float*>(data); }
};

// Strides of a packed tensor of type t and shape ne.
void packed_strides(DType t, const int64_t ne[kMaxDims], size_t nb[kMaxDims]);
bool same_shape(const Tensor* a, const Tensor* b);

} // namespace dd
