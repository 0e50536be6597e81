#include "fusion.h"

#include "../dtype.h"

namespace dd::cpu {
namespace {

static_assert(Epilogue::kMaxSteps == kMaxFusedSteps, "an Epilogue holds a whole chain");

bool fusable_producer(const Tensor* t) {
    if (t->op != Op::Linear && t->op != Op::Conv2d) return false;
    const DType w = t->src[1]->type;
    return w == DType::F32 || w == DType::F16 || w == DType::BF16;
}

} // namespace

Fusions find_fusions(const std::vector<Tensor*>& order, size_t n_tensors) {
    return dd::find_fusions(order, n_tensors, fusable_producer, kMaxFusedSteps);
}

Epilogue make_epilogue(const Tensor* t, const std::vector<Tensor*>& chain) {
    Epilogue e;
    e.origin = t->f32();
    for (const FusedStep& f : fused_steps(t, chain)) {
        EpilogueStep& s = e.steps[e.count++];
        s.kind = f.kind == FusedStep::Unary ? EpilogueStep::Act : f.kind == FusedStep::Add ? EpilogueStep::Add : EpilogueStep::Mul;
        s.act = Activation(f.op);
        if (f.other) s.other = f.other->f32();
        s.period = f.period;
    }
    return e;
}

} // namespace dd::cpu
