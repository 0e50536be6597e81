// A Graph owns the tensors of one computation. Building is lazy: the op functions in ops.h
// only record nodes; a backend runs them later in the order schedule() gives.
#pragma once
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "tensor.h"

namespace dd {

class Graph {
public:
    Graph() = default;
    Graph(const Graph&) = delete;
    Graph& operator=(const Graph&) = delete;

    // A leaf over memory the caller keeps alive (e.g. a weight inside the mmapped model).
    Tensor* external(DType type, const int64_t ne[kMaxDims], const void* data, const std::string& name);
    // A leaf whose zero-initialised host buffer the graph owns; fill it through t->data.
    Tensor* input(DType type, int64_t ne0, int64_t ne1 = 1, int64_t ne2 = 1, int64_t ne3 = 1,
                  const std::string& name = "");
    // A graph-owned leaf holding a copy of `values` (f32), e.g. a positional table.
    Tensor* constant(const std::vector<float>& values, int64_t ne0, int64_t ne1 = 1, int64_t ne2 = 1,
                     int64_t ne3 = 1, const std::string& name = "");
    // Keeps an op lookup table alive as long as the graph.
    const int32_t* own_table(std::vector<int32_t> table);

    // Used by ops.cpp: a new (contiguous) node of the given op and shape.
    Tensor* new_node(Op op, DType type, const int64_t ne[kMaxDims]);

    // Nodes created from now on belong to the named stage (e.g. "any-view backbone"); backends
    // report time per stage. Stage 0 is "other".
    void set_stage(const std::string& name);
    const std::vector<std::string>& stages() const { return stages_; }

    // Marks t as a result: it stays valid after compute and is never overwritten.
    void output(Tensor* t);
    const std::vector<Tensor*>& outputs() const { return outputs_; }

    // Non-leaf nodes needed by the outputs, each after its sources (stable DFS order).
    std::vector<Tensor*> schedule() const;
    size_t size() const { return tensors_.size(); }

private:
    Tensor* add(Tensor t);
    std::deque<Tensor> tensors_;
    std::vector<std::unique_ptr<std::vector<unsigned char>>> owned_;
    std::vector<std::unique_ptr<std::vector<int32_t>>> tables_;
    std::vector<Tensor*> outputs_;
    std::vector<std::string> stages_{"other"};
    int stage_ = 0;
};

} // namespace dd
