#include "fusion.h"

#include "../dtype.h"

namespace dd::cpu {
namespace {

bool fusable_producer(const Tensor* t) {
    if (t->op != Op::Linear && t->op != Op::Conv2d) return false;
    const DType w = t->src[1]->type;
    return w == DType::F32 || w == DType::F16 || w == DType::BF16;
}

} // namespace

Fusions find_fusions(const std::vector<Tensor*>& order, size_t n_tensors) {
    return dd::find_fusions(order, n_tensors, fusable_producer, Epilogue::kMaxSteps);
}

Epilogue make_epilogue(const Tensor* t, const std::vector<Tensor*>& chain) {
    Epilogue e;
    e.origin = t->f32();
    const Tensor* c = t;
    for (const Tensor* u : chain) {
        EpilogueStep& s = e.steps[e.count++];
        if (u->op == Op::Unary) {
            s.kind = EpilogueStep::Act;
            s.act = Activation(u->ip[0]);
        } else {
            const Tensor* o = binary_partner(u, c);
            s.kind = BinaryOp(u->ip[0]) == BinaryOp::Add ? EpilogueStep::Add : EpilogueStep::Mul;
            s.other = o->f32();
            s.period = same_shape(o, u) ? 0 : o->ne[0];
        }
        c = u;
    }
    return e;
}

} // namespace dd::cpu
