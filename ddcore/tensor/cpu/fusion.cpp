#include "fusion.h"

#include "../dtype.h"

namespace dd::cpu {
namespace {

// Block-quantized weights may take another GEMM path (the int8 kernels), which has no epilogue.
bool fusable_producer(const Tensor* t) {
    if (t->op != Op::Linear && t->op != Op::Conv2d) return false;
    const DType w = t->src[1]->type;
    return w == DType::F32 || w == DType::F16 || w == DType::BF16;
}

// The other operand of a binary consumer u of c, or null if u cannot join c's chain: only
// Add and Mul (commutative, so the operand order does not matter), c at u's full shape, and
// the other contiguous F32, either of u's shape or one row repeated (ne0, 1, 1, 1).
const Tensor* binary_partner(const Tensor* u, const Tensor* c) {
    const BinaryOp op = BinaryOp(u->ip[0]);
    if (op != BinaryOp::Add && op != BinaryOp::Mul) return nullptr;
    if ((u->src[0] == c) == (u->src[1] == c)) return nullptr;  // c on exactly one side
    const Tensor* o = u->src[0] == c ? u->src[1] : u->src[0];
    if (!same_shape(c, u) || o->type != DType::F32 || !o->is_contiguous()) return nullptr;
    const bool row = o->ne[0] == u->ne[0] && o->nelements() == o->ne[0];
    return same_shape(o, u) || row ? o : nullptr;
}

} // namespace

Fusions find_fusions(const std::vector<Tensor*>& order, size_t n_tensors) {
    Fusions f;
    f.storage_of.assign(n_tensors, nullptr);
    f.chain.resize(n_tensors);
    std::vector<int> uses(n_tensors, 0), pos(n_tensors, -1);
    std::vector<Tensor*> consumer(n_tensors, nullptr);
    for (int i = 0; i < int(order.size()); ++i) {
        Tensor* t = order[size_t(i)];
        pos[size_t(t->id)] = i;
        for (Tensor* s : t->src)
            if (s) {
                ++uses[size_t(s->id)];
                consumer[size_t(s->id)] = t;
            }
    }
    // An operand is ready for t's epilogue if it is a leaf or was computed before t.
    auto ready = [&](const Tensor* o, const Tensor* t) {
        const Tensor* r = o->view_src ? o->view_src : o;
        return r->op == Op::Leaf || (pos[size_t(r->id)] >= 0 && pos[size_t(r->id)] < pos[size_t(t->id)] &&
                                     pos[size_t(o->id)] < pos[size_t(t->id)]);
    };
    for (Tensor* t : order) {
        if (!fusable_producer(t) || f.storage_of[size_t(t->id)]) continue;
        std::vector<Tensor*>& chain = f.chain[size_t(t->id)];
        for (Tensor* c = t; int(chain.size()) < Epilogue::kMaxSteps;) {
            if (c->is_output || uses[size_t(c->id)] != 1) break;
            Tensor* u = consumer[size_t(c->id)];
            const bool ok = u->op == Op::Unary ||
                            (u->op == Op::Binary && binary_partner(u, c) && ready(binary_partner(u, c), t));
            if (!ok) break;
            chain.push_back(u);
            f.storage_of[size_t(u->id)] = t;
            c = u;
        }
    }
    return f;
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
