// Weight lookup by name prefix, vision.cpp style: `m["blk"][3]["attn"].w("qkv.weight")`
// reads like the PyTorch module path. Each weight becomes a graph leaf pointing into the
// mmapped GGUF (no copy); a weight used twice in one graph is one leaf.
#pragma once
#include <map>
#include <memory>
#include <string>

#include "tensor/graph.h"

namespace dd {

class GgufFile;
struct PrecomputedTables;

// The weights of one graph: the file plus the leaves created so far.
class GraphWeights {
public:
    GraphWeights(Graph& g, const GgufFile& f) : g_(g), f_(f) {}
    Tensor* get(const std::string& name);   // throws naming the file and the tensor
    Tensor* find(const std::string& name);  // nullptr when the file lacks it
    Graph& graph() { return g_; }
    const GgufFile& file() const { return f_; }
    // Tables computed at load time (precomputed.h); null: compute them in the graph.
    void use_tables(const PrecomputedTables* t) { tables_ = t; }
    // A precomputed table as a leaf of shape ne (no copy), or null when there is none.
    Tensor* table(const std::string& name, const int64_t ne[kMaxDims]);

private:
    Graph& g_;
    const GgufFile& f_;
    const PrecomputedTables* tables_ = nullptr;
    std::map<std::string, Tensor*> leaves_;
};

class Module {
public:
    Module(GraphWeights& w, std::string prefix) : w_(&w), prefix_(std::move(prefix)) {}
    Module operator[](const std::string& child) const { return Module(*w_, prefix_ + child + "."); }
    Module operator[](int index) const { return (*this)[std::to_string(index)]; }
    Tensor* w(const std::string& name) const { return w_->get(prefix_ + name); }
    Tensor* find(const std::string& name) const { return w_->find(prefix_ + name); }
    bool has(const std::string& name) const { return find(name) != nullptr; }
    // The module's own "weight" / "bias" (bias may be absent).
    Tensor* weight() const { return w("weight"); }
    Tensor* bias() const { return find("bias"); }
    Graph& graph() const { return w_->graph(); }
    GraphWeights& weights() const { return *w_; }
    const std::string& prefix() const { return prefix_; }
    // Value of a one-element F32 weight (e.g. a learned scalar) read at graph-build time.
    float scalar(const std::string& name) const;

private:
    GraphWeights* w_;
    std::string prefix_;
};

} // namespace dd
