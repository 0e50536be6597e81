// The interface every compute backend implements. Model code builds a Graph and hands it to
// a Backend; it never knows which one runs it.
#pragma once
#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "graph.h"

namespace dd {

// Time and work spent per op kind during the last compute.
struct OpStats {
    Op op;
    int count = 0;
    double seconds = 0;
    double flops = 0;
};

// Time and work per graph stage (Graph::set_stage) during the last compute.
struct StageStats {
    std::string name;
    double seconds = 0;
    double flops = 0;
};

// One node's time in the last profiled compute (fused epilogue nodes are in their producer's).
struct NodeTime {
    const Tensor* node;
    double seconds;
};

struct ComputeOptions {
    // Called after each node; returning false cancels the run (compute then throws dd::Error
    // "cancelled"). done counts finished nodes out of total; stage indexes Graph::stages().
    std::function<bool(int done, int total, int stage)> progress;
    bool profile = false;  // collect OpStats and NodeTimes (adds a clock read per node)
};

class Backend {
public:
    virtual ~Backend() = default;
    virtual std::string name() const = 0;
    // Plans activation memory, runs every node the outputs need. Leaves must have data.
    virtual void compute(Graph& g, const ComputeOptions& opt = {}) = 0;
    // Copies a computed (or leaf) tensor into dst as contiguous elements of its type.
    virtual void read(const Tensor* t, void* dst) const = 0;
    // Activation arena of the last compute, in bytes, and what it would be without reuse.
    virtual size_t peak_bytes() const = 0;
    virtual size_t naive_bytes() const = 0;
    virtual const std::vector<OpStats>& stats() const = 0;
    virtual const std::vector<StageStats>& stage_stats() const = 0;
    // Per node, in run order; valid while the graph lives; empty unless the compute profiled.
    virtual const std::vector<NodeTime>& node_times() const = 0;
    // Nominal peak FLOP/s of the hardware for this backend's GEMM arithmetic (CPU: f32 FMA on
    // the active ISA x threads at the nominal clock, twice that for cpu:bf16 on AVX512_BF16; GPU: the tensor cores at 16-bit precision,
    // the FP32 cores at F32), for "% of peak" in benchmarks; 0 when unknown.
    virtual double peak_flops() const = 0;
};

// "cpu" (always available), "cpu:bf16" (the Linear layers' GEMM operands rounded to bf16);
// "cuda" (F32, matches the CPU), "cuda:bf16" or "cuda:f16" (16-bit GEMM and attention
// operands) on GPU `gpu_device` when built with DD_CUDA; unknown names throw dd::Error listing
// the choices.
std::unique_ptr<Backend> make_backend(const std::string& name, int threads = 0, int gpu_device = 0);
// Whether "cuda" backends can start here (built with DD_CUDA, a device and driver present);
// else false and, in *why, the reason.
bool cuda_available(std::string* why);
const char* op_name(Op op);
// Multiply-add work of one node, 2 FLOP per multiply-add (elementwise ops count 0).
double node_flops(const Tensor* t);

} // namespace dd
