#include "backend.h"

#include "cpu/cpu_backend.h"
#include "error.h"
#ifdef DD_WITH_CUDA
#include "cuda/cuda_backend.h"
#endif

namespace dd {

std::unique_ptr<Backend> make_backend(const std::string& name, int threads, int gpu_device) {
    if (name == "cpu") return std::make_unique<cpu::CpuBackend>(threads);
    if (name == "cpu:bf16") return std::make_unique<cpu::CpuBackend>(threads, cpu::MatmulPrecision::BF16);
#ifdef DD_WITH_CUDA
    if (name.rfind("cuda", 0) == 0) return cuda::make_cuda_backend(name, gpu_device);  // threads: host work is tiny
    fail_as(ErrorKind::Backend, "unknown backend '%s' (available: cpu, cpu:bf16, cuda, cuda:bf16, cuda:f16)", name.c_str());
#else
    (void)gpu_device;
    if (name.rfind("cuda", 0) == 0)
        fail_as(ErrorKind::Backend, "backend '%s': this build has no CUDA support (rebuild with -DDD_CUDA=ON)", name.c_str());
    fail_as(ErrorKind::Backend, "unknown backend '%s' (available: cpu, cpu:bf16)", name.c_str());
#endif
}

bool cuda_available(std::string* why) {
#ifdef DD_WITH_CUDA
    return cuda::device_present(why);
#else
    if (why) *why = "this build has no CUDA support (rebuild with -DDD_CUDA=ON)";
    return false;
#endif
}

const char* op_name(Op op) {
    switch (op) {
    case Op::Leaf: return "leaf";
    case Op::View: return "view";
    case Op::Cont: return "cont";
    case Op::Linear: return "linear";
    case Op::Conv2d: return "conv2d";
    case Op::ConvT2d: return "conv_transpose2d";
    case Op::Attention: return "attention";
    case Op::LayerNorm: return "layer_norm";
    case Op::Rope2d: return "rope2d";
    case Op::Unary: return "unary";
    case Op::Binary: return "binary";
    case Op::Affine: return "affine";
    case Op::SwiGlu: return "swiglu";
    case Op::Concat: return "concat";
    case Op::Resize: return "resize";
    }
    return "?";
}

double node_flops(const Tensor* t) {
    switch (t->op) {
    case Op::Linear: return 2.0 * double(t->nrows()) * double(t->ne[0]) * double(t->src[0]->ne[0]);
    case Op::Conv2d: {
        const Tensor* w = t->src[1];
        return 2.0 * double(t->nelements()) * double(w->ne[0] * w->ne[1] * w->ne[2]);
    }
    case Op::ConvT2d: return 2.0 * double(t->nelements()) * double(t->src[1]->ne[0]);
    case Op::Attention: {
        const Tensor* k = t->src[1];
        const double lk = double(k->ne[2]) * (t->table ? t->ip[0] : 1);
        return 4.0 * double(t->ne[0]) * double(t->ne[1]) * double(t->ne[2]) * double(t->ne[3]) * lk;
    }
    default: return 0;
    }
}

} // namespace dd
