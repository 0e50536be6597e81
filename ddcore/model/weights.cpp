#include "weights.h"

#include "tensor/error.h"
#include "precomputed.h"
#include "tensor/gguf.h"

namespace dd {

Tensor* GraphWeights::find(const std::string& name) {
    auto it = leaves_.find(name);
    if (it != leaves_.end()) return it->second;
    const GgufTensor* t = f_.find_tensor(name);
    if (!t) return nullptr;
    int64_t ne[kMaxDims] = {1, 1, 1, 1};
    for (int i = 0; i < t->n_dims; ++i) ne[i] = t->ne[i];
    Tensor* leaf = g_.external(t->type, ne, t->data, name);
    leaves_[name] = leaf;
    return leaf;
}

Tensor* GraphWeights::get(const std::string& name) {
    Tensor* t = find(name);
    if (!t) fail("%s: missing tensor '%s'", f_.path().c_str(), name.c_str());
    return t;
}

Tensor* GraphWeights::table(const std::string& name, const int64_t ne[kMaxDims]) {
    if (!tables_) return nullptr;
    auto it = tables_->values.find(name);
    if (it == tables_->values.end()) return nullptr;
    if (int64_t(it->second.size()) != ne[0] * ne[1] * ne[2] * ne[3])
        fail("precomputed table '%s' has %zu values, expected %lld", name.c_str(), it->second.size(),
             (long long)(ne[0] * ne[1] * ne[2] * ne[3]));
    return g_.external(DType::F32, ne, it->second.data(), name);
}

float Module::scalar(const std::string& name) const {
    Tensor* t = w(name);
    if (t->type != DType::F32 || t->nelements() != 1)
        fail("tensor '%s%s' must be a single f32 value", prefix_.c_str(), name.c_str());
    return *t->f32();
}

} // namespace dd
