#include "graph.h"

#include <cstring>

#include "error.h"

namespace dd {

Tensor* Graph::add(Tensor t) {
    t.graph = this;
    t.id = int(tensors_.size());
    tensors_.push_back(std::move(t));
    return &tensors_.back();
}

Tensor* Graph::external(DType type, const int64_t ne[kMaxDims], const void* data, const std::string& name) {
    Tensor t;
    t.type = type;
    for (int i = 0; i < kMaxDims; ++i) t.ne[i] = ne[i];
    packed_strides(type, t.ne, t.nb);
    t.data = const_cast<void*>(data);
    t.name = name;
    return add(std::move(t));
}

Tensor* Graph::input(DType type, int64_t ne0, int64_t ne1, int64_t ne2, int64_t ne3, const std::string& name) {
    const int64_t ne[kMaxDims] = {ne0, ne1, ne2, ne3};
    for (int64_t n : ne)
        if (n <= 0) fail("tensor '%s': every dimension must be positive", name.c_str());
    Tensor t;
    t.type = type;
    for (int i = 0; i < kMaxDims; ++i) t.ne[i] = ne[i];
    packed_strides(type, t.ne, t.nb);
    owned_.push_back(std::make_unique<std::vector<unsigned char>>(t.nbytes(), 0));
    t.data = owned_.back()->data();
    t.graph_owned = true;
    t.name = name;
    return add(std::move(t));
}

Tensor* Graph::constant(const std::vector<float>& values, int64_t ne0, int64_t ne1, int64_t ne2, int64_t ne3,
                        const std::string& name) {
    Tensor* t = input(DType::F32, ne0, ne1, ne2, ne3, name);
    if (int64_t(values.size()) != t->nelements())
        fail("constant '%s': %zu values for shape %s", name.c_str(), values.size(), t->shape_str().c_str());
    std::memcpy(t->data, values.data(), values.size() * sizeof(float));
    return t;
}

const int32_t* Graph::own_table(std::vector<int32_t> table) {
    tables_.push_back(std::make_unique<std::vector<int32_t>>(std::move(table)));
    return tables_.back()->data();
}

Tensor* Graph::new_node(Op op, DType type, const int64_t ne[kMaxDims]) {
    Tensor t;
    t.op = op;
    t.type = type;
    for (int i = 0; i < kMaxDims; ++i) {
        if (ne[i] <= 0) fail("internal error: node with non-positive dimension %lld", (long long)ne[i]);
        t.ne[i] = ne[i];
    }
    packed_strides(type, t.ne, t.nb);
    t.stage = stage_;
    return add(std::move(t));
}

void Graph::set_stage(const std::string& name) {
    for (size_t i = 0; i < stages_.size(); ++i)
        if (stages_[i] == name) {
            stage_ = int(i);
            return;
        }
    stages_.push_back(name);
    stage_ = int(stages_.size()) - 1;
}

void Graph::output(Tensor* t) {
    DD_CHECK(t && t->graph == this);
    if (!t->is_output) outputs_.push_back(t);
    t->is_output = true;
}

std::vector<Tensor*> Graph::schedule() const {
    std::vector<Tensor*> order;
    std::vector<char> state(tensors_.size(), 0);  // 0 new, 1 on stack, 2 done
    // Iterative DFS: model graphs are deep (hundreds of chained nodes).
    std::vector<std::pair<Tensor*, int>> stack;
    for (Tensor* out : outputs_) {
        stack.push_back({out, 0});
        while (!stack.empty()) {
            auto& [t, next] = stack.back();
            if (state[t->id] == 2) { stack.pop_back(); continue; }
            state[t->id] = 1;
            if (next < 3) {
                Tensor* s = t->src[next++];
                if (s && state[s->id] == 0) stack.push_back({s, 0});
                else DD_CHECK(!s || state[s->id] == 2);
                continue;
            }
            state[t->id] = 2;
            if (t->op != Op::Leaf) order.push_back(t);
            stack.pop_back();
        }
    }
    return order;
}

} // namespace dd
