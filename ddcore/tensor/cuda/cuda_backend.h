// CUDA backend: the same graphs on one NVIDIA GPU. Activations live in one device arena placed
// by the CPU planner; weights are uploaded once and cached by host pointer; graph-owned inputs
// are uploaded at every compute; every node runs on one stream with no host round-trip.
// Keep one backend per loaded model: its weight cache is what makes the second clip cheap.
// This header carries no CUDA types so plain C++ files can include it.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "../backend.h"

namespace dd::cuda {

// What GEMM-like ops (linear, conv, conv-transpose) feed the tensor cores. Activations stay
// F32 in memory; F32 matches the CPU backend (no TF32), BF16/F16 round GEMM inputs.
enum class Precision { F32, BF16, F16 };

class CudaBackend : public Backend {
public:
    // Throws dd::Error (ErrorKind::Backend) when no usable device or driver is present.
    explicit CudaBackend(Precision precision = Precision::F32, int device = 0);
    ~CudaBackend() override;
    std::string name() const override;
    void compute(Graph& g, const ComputeOptions& opt) override;
    void read(const Tensor* t, void* dst) const override;
    size_t peak_bytes() const override { return arena_bytes_; }
    size_t naive_bytes() const override { return naive_bytes_; }
    const std::vector<OpStats>& stats() const override { return stats_; }
    const std::vector<StageStats>& stage_stats() const override { return stage_stats_; }
    const std::vector<NodeTime>& node_times() const override { return node_times_; }
    double peak_flops() const override;
    // Device memory in use at the end of the last compute (arena, cached weights, scratch pool).
    size_t device_bytes_in_use() const;
    // How many computes replayed a captured CUDA graph (the third and later identical ones).
    int64_t graph_replays() const;
    // CUDA graph capture and replay. On by default for F32 only: in bf16 a replayed graph of
    // small GEMMs gave wrong results on an H100 (docs/cuda.md), and until a fix is confirmed on
    // a GPU the 16-bit precisions launch every compute eagerly. DD_CUDA_GRAPHS=1|0 sets it
    // at start-up; the tests turn it on to keep testing replay in every precision.
    void set_graphs(bool on);

    struct Impl;

private:
    std::unique_ptr<Impl> impl_;
    size_t arena_bytes_ = 0, naive_bytes_ = 0;
    std::vector<OpStats> stats_;
    std::vector<StageStats> stage_stats_;
    std::vector<NodeTime> node_times_;
};

// How the tensor-core attention stages key/value tiles: Auto takes Packed (16-bit copies made
// first, tiles copied by cp.async) while the copies fit the scratch budget and InPlace (F32
// rows read and rounded by every block) past it. Forcing one serves tests and comparisons;
// DD_CUDA_ATTN=packed|inplace sets it at start-up.
enum class AttnStaging { Auto, Packed, InPlace };
void set_attention_staging(AttnStaging s);
AttnStaging attention_staging();

// "cuda", "cuda:f32", "cuda:bf16", "cuda:f16" on GPU `device`.
std::unique_ptr<Backend> make_cuda_backend(const std::string& name, int device = 0);
// Whether a CUDA device and a recent enough driver are present; else why not.
bool device_present(std::string* why);

} // namespace dd::cuda
