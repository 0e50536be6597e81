#include "fusion.h"

namespace dd {

const Tensor* binary_partner(const Tensor* u, const Tensor* c) {
    const BinaryOp op = BinaryOp(u->ip[0]);
    if (op != BinaryOp::Add && op != BinaryOp::Mul) return nullptr;
    if ((u->src[0] == c) == (u->src[1] == c)) return nullptr;  // c on exactly one side
    const Tensor* o = u->src[0] == c ? u->src[1] : u->src[0];
    if (!same_shape(c, u) || o->type != DType::F32 || !o->is_contiguous()) return nullptr;
    const bool row = o->ne[0] == u->ne[0] && o->nelements() == o->ne[0];
    return same_shape(o, u) || row ? o : nullptr;
}

Fusions find_fusions(const std::vector<Tensor*>& order, size_t n_tensors, bool (*producer)(const Tensor*),
                     int max_steps) {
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
        if (!producer(t) || f.storage_of[size_t(t->id)]) continue;
        std::vector<Tensor*>& chain = f.chain[size_t(t->id)];
        for (Tensor* c = t; int(chain.size()) < max_steps;) {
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

std::vector<FusedStep> fused_steps(const Tensor* t, const std::vector<Tensor*>& chain) {
    std::vector<FusedStep> steps;
    const Tensor* c = t;
    for (const Tensor* u : chain) {
        FusedStep s;
        if (u->op == Op::Unary) {
            s.op = UnaryOp(u->ip[0]);
        } else {
            s.other = binary_partner(u, c);
            s.kind = BinaryOp(u->ip[0]) == BinaryOp::Add ? FusedStep::Add : FusedStep::Mul;
            s.period = same_shape(s.other, u) ? 0 : s.other->ne[0];
        }
        steps.push_back(s);
        c = u;
    }
    return steps;
}

} // namespace dd
