// Graph-level fusion for the CPU backend: a Linear or Conv2d node followed by a chain of
// elementwise nodes (activation, residual add, LayerScale multiply) that nothing else reads
// runs as one GEMM whose epilogue applies the chain tile by tile (kernels.h, Epilogue). The
// chain's nodes are not run; they share the producer's storage (plan_memory's storage_of).
// The graph itself is not changed.
#pragma once
#include <vector>

#include "../tensor.h"
#include "kernels.h"

namespace dd::cpu {

struct Fusions {
    std::vector<Tensor*> storage_of;           // by id: the producer a fused node is computed into
    std::vector<std::vector<Tensor*>> chain;   // by id of a producer: its fused nodes, in order
};

// order: the schedule (each node after its sources).
Fusions find_fusions(const std::vector<Tensor*>& order, size_t n_tensors);

// The epilogue of producer t's chain, once storage is assigned (t->data and the operands').
Epilogue make_epilogue(const Tensor* t, const std::vector<Tensor*>& chain);

} // namespace dd::cpu
