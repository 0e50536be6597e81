#include "cam_dec.h"

namespace dd {

Tensor* cam_dec_forward(const Module& m, Tensor* cam_feat) {
    const int64_t S = cam_feat->ne[2];
    Tensor* x = reshape(cont(cam_feat), cam_feat->ne[0], S);
    x = relu(linear(m["backbone"]["0"], x));
    x = relu(linear(m["backbone"]["2"], x));
    Tensor* t = linear(m["fc_t"], x);
    Tensor* q = linear(m["fc_qvec"], x);
    Tensor* fov = relu(linear(m["fc_fov"]["0"], x));
    return concat(concat(t, q, 0), fov, 0);
}

} // namespace dd
