#include "model/weight_check.h"

#include "model/hparams.h"
#include "model/tensor_inventory.h"
#include "tensor/error.h"
#include "tensor/gguf.h"

namespace dd {

namespace {

// GGUF order, innermost first: "[24, 72]".
std::string ne_string(const std::vector<int64_t>& ne) {
    std::string r = "[";
    for (size_t i = 0; i < ne.size(); ++i) r += (i ? ", " : "") + std::to_string(ne[i]);
    return r + "]";
}

} // namespace

void check_model_tensors(const GgufFile& f, const HParams& hp) {
    for (const TensorSpec& spec : model_tensors(hp)) {
        const GgufTensor* t = f.find_tensor(spec.gguf);
        if (!t) fail("%s: missing tensor '%s', which the file's hyper-parameters call for (%s)", f.path().c_str(),
                     spec.gguf.c_str(), spec.origin.c_str());
        const std::vector<int64_t> want = gguf_ne(spec.kind, spec.shape);
        const std::vector<int64_t> have(t->ne, t->ne + t->n_dims);
        if (have != want)
            fail("%s: tensor '%s' has shape %s, but the file's hyper-parameters (%s) give %s", f.path().c_str(), spec.gguf.c_str(),
                 ne_string(have).c_str(), spec.origin.c_str(), ne_string(want).c_str());
    }
}

} // namespace dd
