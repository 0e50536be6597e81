// CPU backend: one host arena planned by liveness; nodes run in schedule order, each kernel
// parallel inside with OpenMP. Elementwise chains after a Linear or Conv2d run in its GEMM's
// epilogue (fusion.h).
#pragma once
#include <vector>

#include "../backend.h"
#include "../planner.h"
#include "kernels.h"

namespace dd::cpu {

// "cpu:bf16" (precision BF16) runs every matmul on bf16 operands (MatmulPrecision in
// kernels.h): the Linear layers and the kernel = stride transposed convolutions, which are
// matmuls. Convolutions, attention and the rest stay f32.
class CpuBackend : public Backend {
public:
    explicit CpuBackend(int threads, MatmulPrecision precision = MatmulPrecision::F32);
    std::string name() const override { return precision_ == MatmulPrecision::BF16 ? "cpu:bf16" : "cpu"; }
    void compute(Graph& g, const ComputeOptions& opt) override;
    void read(const Tensor* t, void* dst) const override;
    size_t peak_bytes() const override { return plan_.arena_bytes; }
    size_t naive_bytes() const override { return plan_.naive_bytes; }
    const std::vector<OpStats>& stats() const override { return stats_; }
    const std::vector<StageStats>& stage_stats() const override { return stage_stats_; }
    const std::vector<NodeTime>& node_times() const override { return node_times_; }
    double peak_flops() const override;

private:
    int threads_;
    MatmulPrecision precision_;
    MemoryPlan plan_;
    std::vector<unsigned char> arena_;
    std::vector<OpStats> stats_;
    std::vector<StageStats> stage_stats_;
    std::vector<NodeTime> node_times_;
};

// Runs one non-leaf node whose sources and own storage are in place.
void run_node(Tensor* t);

} // namespace dd::cpu
