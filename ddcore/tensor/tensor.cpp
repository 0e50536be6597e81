#include "tensor.h"

#include "error.h"

namespace dd {

void packed_strides(DType t, const int64_t ne[kMaxDims], size_t nb[kMaxDims]) {
    const DTypeTraits& tr = dtype_traits(t);
    nb[0] = tr.block_bytes;
    nb[1] = dtype_row_bytes(t, ne[0]);
    for (int i = 2; i < kMaxDims; ++i) nb[i] = nb[i - 1] * size_t(ne[i - 1]);
}

size_t Tensor::nbytes() const {
    return dtype_row_bytes(type, ne[0]) * size_t(ne[1]) * size_t(ne[2]) * size_t(ne[3]);
}

bool Tensor::is_contiguous() const {
    size_t p[kMaxDims];
    packed_strides(type, ne, p);
    for (int i = 0; i < kMaxDims; ++i)
        if (ne[i] > 1 && nb[i] != p[i]) return false;
    return true;
}

bool Tensor::rows_contiguous() const { return ne[0] == 1 || nb[0] == dtype_traits(type).block_bytes; }

int Tensor::n_dims() const {
    for (int i = kMaxDims - 1; i > 0; --i)
        if (ne[i] > 1) return i + 1;
    return 1;
}

std::string Tensor::shape_str() const {
    return strfmt("[%lld, %lld, %lld, %lld]", (long long)ne[0], (long long)ne[1], (long long)ne[2],
                  (long long)ne[3]);
}

bool same_shape(const Tensor* a, const Tensor* b) {
    for (int i = 0; i < kMaxDims; ++i)
        if (a->ne[i] != b->ne[i]) return false;
    return true;
}

} // namespace dd
