// Graph-level fusion shared by the backends: a GEMM node (Linear, Conv2d) followed by a chain of
// elementwise nodes (activations, residual adds, LayerScale multiplies) that nothing else reads
// can run as the GEMM plus one epilogue over its output. The chain's nodes are then not run on
// their own; they share the producer's storage (plan_memory's storage_of). The graph itself is
// not changed. Each backend says which producers it fuses and how it applies the chain.
#pragma once
#include <vector>

#include "tensor.h"

namespace dd {

// Chains stop at this many nodes (the epilogues' fixed step arrays).
constexpr int kMaxFusedSteps = 4;

struct Fusions {
    std::vector<Tensor*> storage_of;          // by id: the producer a fused node is computed into
    std::vector<std::vector<Tensor*>> chain;  // by id of a producer: its fused nodes, in order
};

// order: the schedule (each node after its sources). producer: whether a node may take a chain
// (it must be a Linear or Conv2d); chains stop at max_steps nodes.
Fusions find_fusions(const std::vector<Tensor*>& order, size_t n_tensors, bool (*producer)(const Tensor*),
                     int max_steps);

// One fused node as an epilogue applies it: an activation, or + / × `other`, which has the
// output's shape (period 0) or is one row of `period` values repeated.
struct FusedStep {
    enum Kind { Unary, Add, Mul };
    Kind kind = Unary;
    UnaryOp op = UnaryOp::Relu;   // Unary
    const Tensor* other = nullptr;  // Add, Mul
    int64_t period = 0;
};
// The steps of producer t's chain, in order.
std::vector<FusedStep> fused_steps(const Tensor* t, const std::vector<Tensor*>& chain);

// The other operand of binary chain node u whose chain operand is c: a contiguous F32 tensor of
// u's shape, or one row of u->ne[0] values repeated. Null when u cannot join c's chain (only
// Add and Mul, which are commutative, so the operand order does not matter).
const Tensor* binary_partner(const Tensor* u, const Tensor* c);

} // namespace dd
