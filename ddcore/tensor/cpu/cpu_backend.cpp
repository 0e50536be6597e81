#include "cpu_backend.h"

#include <chrono>
#include <cstring>

#include "../error.h"
#include "fusion.h"
#include "kernels.h"
#include "node_ops.h"

namespace dd::cpu {

namespace {

// The matmul precision is per thread: set for one compute, restored however it ends.
class ScopedMatmulPrecision {
public:
    explicit ScopedMatmulPrecision(MatmulPrecision p) : saved_(matmul_precision()) { set_matmul_precision(p); }
    ~ScopedMatmulPrecision() { set_matmul_precision(saved_); }
    ScopedMatmulPrecision(const ScopedMatmulPrecision&) = delete;
    ScopedMatmulPrecision& operator=(const ScopedMatmulPrecision&) = delete;

private:
    MatmulPrecision saved_;
};

} // namespace

CpuBackend::CpuBackend(int threads, MatmulPrecision precision) : threads_(threads), precision_(precision) {
    set_threads(threads);
}

double CpuBackend::peak_flops() const {
    const int n = peak_cores(threads_ > 0 ? threads_ : threads());
    // vdpbf16ps does twice the multiply-adds of an f32 FMA per instruction.
    const double per_core = peak_gflops_per_core(active_isa()) *
                            (precision_ == MatmulPrecision::BF16 && bf16_dot_active() ? 2 : 1);
    return 1e9 * n * per_core;
}

void CpuBackend::compute(Graph& g, const ComputeOptions& opt) {
    set_threads(threads_);
    const ScopedMatmulPrecision precision(precision_);
    const Fusions fused = find_fusions(g.schedule(), g.size());
    plan_ = plan_memory(g, fused.storage_of);
    arena_.resize(plan_.arena_bytes);  // grows only; reused across calls
    for (Tensor* t : plan_.order) {
        if (t->op == Op::View) continue;
        t->data = arena_.data() + plan_.offset[t->id];
    }
    for (Tensor* t : plan_.order)
        if (t->op == Op::View) t->data = static_cast<unsigned char*>(t->view_src->data) + t->view_offset;

    stats_.clear();
    stage_stats_.clear();
    node_times_.clear();
    for (const std::string& s : g.stages()) stage_stats_.push_back(StageStats{s});
    std::vector<int> slot(int(Op::Resize) + 1, -1);
    const int total = int(plan_.order.size());
    for (int i = 0; i < total; ++i) {
        Tensor* t = plan_.order[i];
        for (Tensor* s : t->src)
            if (s && !s->data) fail("tensor '%s' (input of '%s') has no data", s->name.c_str(), t->name.c_str());
        // A fused node was computed by its producer's epilogue (its time is the producer's).
        const bool done = fused.storage_of[size_t(t->id)] != nullptr;
        auto t0 = opt.profile ? std::chrono::steady_clock::now() : std::chrono::steady_clock::time_point{};
        const std::vector<Tensor*>& chain = fused.chain[size_t(t->id)];
        if (!chain.empty()) {
            const Epilogue epi = make_epilogue(t, chain);
            t->op == Op::Linear ? run_linear(t, &epi) : run_conv2d(t, &epi);
        } else if (t->op != Op::View && !done) {
            run_node(t);
        }
        if (opt.profile && !done) {
            double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            int& k = slot[int(t->op)];
            if (k < 0) {
                k = int(stats_.size());
                stats_.push_back(OpStats{t->op});
            }
            stats_[k].count++;
            stats_[k].seconds += sec;
            stats_[k].flops += node_flops(t);
            stage_stats_[size_t(t->stage)].seconds += sec;
            stage_stats_[size_t(t->stage)].flops += node_flops(t);
            if (t->op != Op::View) node_times_.push_back(NodeTime{t, sec});
        }
        if (opt.progress && !opt.progress(i + 1, total, t->stage)) fail_as(ErrorKind::Cancelled, "cancelled");
    }
}

void CpuBackend::read(const Tensor* t, void* dst) const {
    if (!t->data) fail("tensor '%s' has not been computed", t->name.c_str());
    if (t->is_contiguous()) {
        std::memcpy(dst, t->data, t->nbytes());
        return;
    }
    if (t->type != DType::F32) fail("read: strided tensor '%s' must be f32", t->name.c_str());
    copy_strided_f32(t, static_cast<float*>(dst));
}

void run_node(Tensor* t) {
    switch (t->op) {
    case Op::Leaf:
    case Op::View: return;
    case Op::Cont: return run_cont(t);
    case Op::Concat: return run_concat(t);
    case Op::Linear: return run_linear(t);
    case Op::Conv2d: return run_conv2d(t);
    case Op::ConvT2d: return run_conv_transpose2d(t);
    case Op::Attention: return run_attention(t);
    case Op::LayerNorm: return run_layer_norm(t);
    case Op::Rope2d: return run_rope2d(t);
    case Op::Unary: return run_unary(t);
    case Op::Binary: return run_binary(t);
    case Op::Affine: return run_affine(t);
    case Op::SwiGlu: return run_swiglu(t);
    case Op::Resize: return run_resize(t);
    }
    fail("internal error: unknown op %d", int(t->op));
}

} // namespace dd::cpu
