// CudaBackend: device discovery, the activation arena, the weight cache, input uploads and the
// node loop. Per compute: plan (CPU planner), upload inputs and host-built tables in one go,
// launch every node on one stream, synchronise once at the end.
#include "cuda_backend.h"

#include <cstdlib>
#include <cstring>
#include <unordered_map>

#include "../cpu/node_ops.h"
#include "../fnv1a.h"
#include "../fusion.h"
#include "../planner.h"
#include "common.cuh"
#include "ops.cuh"

namespace dd::cuda {

void cuda_fail(cudaError_t e, const char* what, const char* file, int line) {
    fail_as(ErrorKind::Backend, "CUDA error: %s (%s) in %s at %s:%d", cudaGetErrorString(e), cudaGetErrorName(e),
            what, file, line);
}

void cublas_fail(cublasStatus_t s, const char* what, const char* file, int line) {
    fail_as(ErrorKind::Backend, "cuBLAS error %d (%s) in %s at %s:%d", int(s), cublasGetStatusString(s), what, file,
            line);
}

size_t blob_append(std::vector<unsigned char>& blob, const void* data, size_t bytes) {
    const size_t off = (blob.size() + 15) / 16 * 16;
    blob.resize(off + (bytes + 15) / 16 * 16, 0);
    if (bytes) std::memcpy(blob.data() + off, data, bytes);
    return off;
}

namespace {

// Grow-only device buffer (arena, inputs, tables); growing first waits for queued work.
class DeviceBuffer {
public:
    ~DeviceBuffer() {
        if (p_) cudaFree(p_);
    }
    char* get(size_t bytes, cudaStream_t s) {
        if (bytes > size_) {
            DD_CUDA_CHECK(cudaStreamSynchronize(s));
            if (p_) DD_CUDA_CHECK(cudaFree(p_));
            p_ = nullptr;
            size_ = 0;
            cudaError_t e = cudaMalloc(&p_, bytes);
            if (e != cudaSuccess) {
                cudaGetLastError();
                size_t free_b = 0, total_b = 0;
                cudaMemGetInfo(&free_b, &total_b);
                fail_as(ErrorKind::Backend, "CUDA: cannot allocate %.2f GB of device memory (%.2f GB free of %.2f GB)",
                        double(bytes) / 1e9, double(free_b) / 1e9, double(total_b) / 1e9);
            }
            size_ = bytes;
        }
        return static_cast<char*>(p_);
    }

private:
    void* p_ = nullptr;
    size_t size_ = 0;
};

constexpr size_t kBlasWorkspace = size_t(32) << 20;  // cuBLAS's recommendation for Hopper

size_t align256(size_t n) { return (n + 255) / 256 * 256; }

const char* precision_name(Precision p) {
    switch (p) {
    case Precision::F32: return "f32";
    case Precision::BF16: return "bf16";
    case Precision::F16: return "f16";
    }
    return "?";
}

} // namespace

struct CudaBackend::Impl {
    Precision precision;
    int device = 0;
    cudaStream_t stream = nullptr;
    cublasHandle_t blas = nullptr;
    // cuBLAS's and cuBLASLt's workspaces, one each: GEMMs sharing a workspace are a known source
    // of wrong results in replayed CUDA graphs, and a bf16 replay went wrong here (H100, CUDA
    // 13.0) while the two libraries shared one (docs/cuda.md).
    void* blas_workspace = nullptr;
    void* lt_workspace = nullptr;
    std::unique_ptr<LtPlans> lt;
    DeviceBuffer arena, inputs, tables;
    // Weights by host address; size and a sample of the bytes guard against an address that
    // now holds another tensor (a model freed and another loaded in its place).
    struct Cached { void* dev; size_t bytes; uint64_t sample; };
    std::unordered_map<const void*, Cached> weights;
    size_t weight_bytes = 0;
    ConvertedWeights converted;  // declared after `weights`: destroyed first
    std::vector<char*> addr;
    std::vector<size_t> table_off;
    const Graph* graph = nullptr;
    std::vector<cudaEvent_t> events;
    // CUDA graph of the node loop: captured on the second compute of one launch sequence (the
    // first fills the converted-weight cache and cuBLAS's workspace), replayed from the third.
    cudaGraphExec_t exec = nullptr;
    uint64_t exec_key = 0, last_key = 0;
    uint64_t failed_key = 0;    // a launch sequence that could not be captured: run it eagerly
    uint64_t weights_epoch = 0;  // bumped when a cached weight is replaced (graphs hold its address)
    bool graphs_enabled = true;  // see CudaBackend::set_graphs
    int64_t replays = 0;         // computes that replayed a captured graph (tests read it)
    double peak_flops = 0;       // nominal, for the precision (see peak_of)
    Fusions fused;               // this compute's GEMM epilogue chains (../fusion.h)

    ~Impl() {
        if (stream) cudaStreamSynchronize(stream);
        if (exec) cudaGraphExecDestroy(exec);
        for (auto& [host, c] : weights) cudaFree(c.dev);
        for (cudaEvent_t e : events) cudaEventDestroy(e);
        lt.reset();
        if (blas) cublasDestroy(blas);
        if (blas_workspace) cudaFree(blas_workspace);
        if (lt_workspace) cudaFree(lt_workspace);
        if (stream) cudaStreamDestroy(stream);
    }

    static uint64_t sample_of(const void* p, size_t bytes) {
        const auto* b = static_cast<const unsigned char*>(p);
        uint64_t h = kFnv1aBasis ^ bytes;
        for (int i = 0; i < 32 && bytes; ++i)  // 32 bytes spread over the tensor
            h = fnv1a_byte(h, b[size_t(i) * (bytes - 1) / 31]);
        return h;
    }

    char* upload_weight(const Tensor* t) {
        const size_t bytes = t->nbytes();
        const uint64_t sample = sample_of(t->data, bytes);
        auto it = weights.find(t->data);
        if (it != weights.end() && it->second.bytes == bytes && it->second.sample == sample)
            return static_cast<char*>(it->second.dev);
        if (it != weights.end()) {
            ++weights_epoch;  // a new copy (or its conversions) may reuse the freed addresses
            weight_bytes -= it->second.bytes;
            DD_CUDA_CHECK(cudaStreamSynchronize(stream));
            converted.drop(it->second.dev);
            cudaFree(it->second.dev);
            weights.erase(it);
        }
        void* dev = nullptr;
        if (cudaMalloc(&dev, bytes ? bytes : 1) != cudaSuccess) {
            cudaGetLastError();
            fail_as(ErrorKind::Backend, "CUDA: out of device memory uploading weight '%s' (%zu bytes; %.2f GB of weights cached)",
                    t->name.c_str(), bytes, double(weight_bytes) / 1e9);
        }
        // Stream-ordered: the kernels of this compute run on the same (non-blocking) stream.
        DD_CUDA_CHECK(cudaMemcpyAsync(dev, t->data, bytes, cudaMemcpyHostToDevice, stream));
        weights[t->data] = Cached{dev, bytes, sample};
        weight_bytes += bytes;
        return static_cast<char*>(dev);
    }

    void run(const Tensor* t, Ctx& c);
    void launch_nodes(const MemoryPlan& plan, Ctx& c, const ComputeOptions& opt);
    uint64_t launch_key(const MemoryPlan& plan, const unsigned char* tables) const;
    void capture_and_launch(const MemoryPlan& plan, Ctx& c, const ComputeOptions& opt, uint64_t key);
};

// Everything a captured launch sequence depends on: every node's op, parameters, shapes,
// strides, whether it has a table, and device addresses; its sources' addresses, types,
// shapes and strides (leaves are not in plan.order, yet kernels read their ne/nb); the table
// buffer and offsets, the precision, the attention staging and the weight cache's epoch
// (converted copies are baked into a graph by address). Equal keys launch identical kernels
// on identical memory; only buffer contents (inputs, tables) differ, and those are uploaded
// before the graph runs.
uint64_t CudaBackend::Impl::launch_key(const MemoryPlan& plan, const unsigned char* tables) const {
    uint64_t h = kFnv1aBasis ^ uint64_t(precision);
    auto mix = [&h](const void* p, size_t n) { h = fnv1a(p, n, h); };
    mix(&tables, sizeof tables);
    mix(&weights_epoch, sizeof weights_epoch);
    const AttnStaging staging = attention_staging();
    mix(&staging, sizeof staging);
    for (const Tensor* t : plan.order) {
        const char* a = addr[size_t(t->id)];
        mix(&t->op, sizeof t->op);
        mix(&t->type, sizeof t->type);
        mix(t->ne, sizeof t->ne);
        mix(t->nb, sizeof t->nb);
        mix(t->ip, sizeof t->ip);
        mix(t->fp, sizeof t->fp);
        mix(&a, sizeof a);
        mix(&table_off[size_t(t->id)], sizeof(size_t));
        const bool has_table = t->table != nullptr;
        mix(&has_table, sizeof has_table);
        for (const Tensor* src : t->src) {
            const char* sa = src ? addr[size_t(src->id)] : nullptr;
            mix(&sa, sizeof sa);
            if (!src) continue;
            mix(&src->type, sizeof src->type);
            mix(src->ne, sizeof src->ne);
            mix(src->nb, sizeof src->nb);
        }
    }
    return h == 0 ? 1 : h;
}

// Records the launches of one compute into a CUDA graph and launches it. Whatever fails
// while capturing (nothing runs then) leaves the stream as it was; the sequence is then run
// eagerly in this call and never captured again.
void CudaBackend::Impl::capture_and_launch(const MemoryPlan& plan, Ctx& c, const ComputeOptions& opt,
                                           uint64_t key) {
    if (exec) DD_CUDA_CHECK(cudaGraphExecDestroy(exec));
    exec = nullptr;
    exec_key = 0;
    DD_CUDA_CHECK(cudaStreamBeginCapture(stream, cudaStreamCaptureModeThreadLocal));
    cudaGraph_t graph = nullptr;
    bool captured = true;
    auto abandon_capture = [&] {
        cudaStreamEndCapture(stream, &graph);
        if (graph) cudaGraphDestroy(graph);
        graph = nullptr;
        cudaGetLastError();
    };
    try {
        launch_nodes(plan, c, opt);
    } catch (const Error& e) {
        abandon_capture();
        if (e.kind() == ErrorKind::Cancelled) throw;
        captured = false;
    } catch (...) {  // bad_alloc, a progress callback's own exception: the stream must not stay capturing
        abandon_capture();
        throw;
    }
    if (captured) {
        captured = cudaStreamEndCapture(stream, &graph) == cudaSuccess && graph &&
                   cudaGraphInstantiate(&exec, graph, 0) == cudaSuccess;
        if (graph) cudaGraphDestroy(graph);
        cudaGetLastError();
    }
    if (!captured) {
        if (exec) cudaGraphExecDestroy(exec);
        exec = nullptr;
        failed_key = key;
        launch_nodes(plan, c, opt);
        return;
    }
    exec_key = key;
    DD_CUDA_CHECK(cudaGraphLaunch(exec, stream));
}

void CudaBackend::Impl::launch_nodes(const MemoryPlan& plan, Ctx& c, const ComputeOptions& opt) {
    const int total = int(plan.order.size());
    for (int i = 0; i < total; ++i) {
        const Tensor* t = plan.order[size_t(i)];
        run(t, c);
        if (opt.profile) DD_CUDA_CHECK(cudaEventRecord(events[size_t(i) + 1], stream));
        if (opt.progress && !opt.progress(i + 1, total, t->stage)) fail_as(ErrorKind::Cancelled, "cancelled");
    }
}

bool device_present(std::string* why) {
    int n = 0, driver = 0, runtime = 0;
    cudaError_t e = cudaGetDeviceCount(&n);
    if (e == cudaSuccess && n > 0) return true;
    cudaGetLastError();
    cudaDriverGetVersion(&driver);
    cudaRuntimeGetVersion(&runtime);
    std::string r = cudaGetErrorString(e);
    if (e == cudaSuccess || e == cudaErrorNoDevice) r = "no CUDA device is present";
    if (e == cudaErrorInsufficientDriver)
        r = driver == 0 ? "no CUDA driver is installed"
                        : strfmt("the CUDA driver (%d.%d) is older than this build's runtime (%d.%d)", driver / 1000,
                                 driver % 1000 / 10, runtime / 1000, runtime % 1000 / 10);
    if (why) *why = r;
    return false;
}

// Nominal dense peak: SMs x clock x FLOP per SM per cycle, on the tensor cores (16-bit inputs,
// F32 accumulation) or the FP32 cores. The per-SM rates are those of the datasheets (A100,
// A10/A40, L40S, H100); unknown architectures give 0.
static double peak_of(const cudaDeviceProp& prop, int clock_khz, Precision precision) {
    const int cc = prop.major * 10 + prop.minor;
    double per_sm = 0;
    if (precision == Precision::F32) per_sm = cc == 80 ? 128 : cc <= 90 ? 256 : 0;
    else per_sm = cc == 80 ? 2048 : cc < 90 ? 1024 : cc == 90 ? 4096 : 0;
    return per_sm * prop.multiProcessorCount * clock_khz * 1e3;
}

CudaBackend::CudaBackend(Precision precision, int device) : impl_(std::make_unique<Impl>()) {
    impl_->precision = precision;
    impl_->device = device;
    std::string why;
    if (!device_present(&why)) fail_as(ErrorKind::Backend, "CUDA backend unavailable: %s; use the cpu backend", why.c_str());
    int n = 0;
    DD_CUDA_CHECK(cudaGetDeviceCount(&n));
    if (device < 0 || device >= n)
        fail_as(ErrorKind::Backend, "CUDA backend: device %d does not exist (%d present)", device, n);
    cudaDeviceProp prop{};
    DD_CUDA_CHECK(cudaGetDeviceProperties(&prop, device));
    if (prop.major < 8)  // the fat binary holds sm_80 and newer (bf16 tensor cores)
        fail_as(ErrorKind::Backend,
                "CUDA backend: device %d (%s) has compute capability %d.%d; this build needs 8.0 or newer "
                "(Ampere, Ada, Hopper); use the cpu backend",
                device, prop.name, prop.major, prop.minor);
    int clock_khz = 0;
    DD_CUDA_CHECK(cudaDeviceGetAttribute(&clock_khz, cudaDevAttrClockRate, device));
    impl_->peak_flops = peak_of(prop, clock_khz, precision);
    DD_CUDA_CHECK(cudaSetDevice(device));
    DD_CUDA_CHECK(cudaStreamCreateWithFlags(&impl_->stream, cudaStreamNonBlocking));
    DD_CUBLAS_CHECK(cublasCreate(&impl_->blas));
    DD_CUBLAS_CHECK(cublasSetStream(impl_->blas, impl_->stream));
    // cuBLAS's workspace is ours, so captured GEMMs never allocate (graph capture forbids it).
    DD_CUDA_CHECK(cudaMalloc(&impl_->blas_workspace, kBlasWorkspace));
    DD_CUBLAS_CHECK(cublasSetWorkspace(impl_->blas, impl_->blas_workspace, kBlasWorkspace));
    DD_CUDA_CHECK(cudaMalloc(&impl_->lt_workspace, kBlasWorkspace));
    impl_->lt = std::make_unique<LtPlans>(impl_->lt_workspace, kBlasWorkspace);
    impl_->graphs_enabled = precision == Precision::F32;
    if (const char* env = std::getenv("DD_CUDA_GRAPHS")) impl_->graphs_enabled = std::strcmp(env, "0") != 0;
    // Plain F32 SGEMM: TF32 would cost the CPU-parity budget (1e-5) by itself.
    DD_CUBLAS_CHECK(cublasSetMathMode(impl_->blas, CUBLAS_DEFAULT_MATH));
    // Keep freed scratch in the pool: ops allocate and drop it at every node.
    cudaMemPool_t pool;
    DD_CUDA_CHECK(cudaDeviceGetDefaultMemPool(&pool, device));
    uint64_t keep = UINT64_MAX;
    DD_CUDA_CHECK(cudaMemPoolSetAttribute(pool, cudaMemPoolAttrReleaseThreshold, &keep));
}

CudaBackend::~CudaBackend() = default;

std::string CudaBackend::name() const {
    return impl_->precision == Precision::F32 ? "cuda" : std::string("cuda:") + precision_name(impl_->precision);
}

int64_t CudaBackend::graph_replays() const { return impl_->replays; }

void CudaBackend::set_graphs(bool on) { impl_->graphs_enabled = on; }

double CudaBackend::peak_flops() const { return impl_->peak_flops; }

size_t CudaBackend::device_bytes_in_use() const {
    size_t free_b = 0, total_b = 0;
    if (cudaMemGetInfo(&free_b, &total_b) != cudaSuccess) return 0;
    return total_b - free_b;
}

void CudaBackend::Impl::run(const Tensor* t, Ctx& c) {
    if (fused.storage_of[size_t(t->id)]) return;  // computed in its producer's epilogue
    const std::vector<Tensor*>* chain = &fused.chain[size_t(t->id)];
    switch (t->op) {
    case Op::Leaf:
    case Op::View: return;
    case Op::Cont: return run_cont(c, t);
    case Op::Concat: return run_concat(c, t);
    case Op::Linear: return run_linear(c, t, chain);
    case Op::Conv2d: return run_conv2d(c, t, chain);
    case Op::ConvT2d: return run_conv_transpose2d(c, t);
    case Op::Attention: return run_attention(c, t);
    case Op::LayerNorm: return run_layer_norm(c, t);
    case Op::Rope2d: return run_rope2d(c, t);
    case Op::Unary:
    case Op::Affine: return run_unary(c, t);
    case Op::Binary: return run_binary(c, t);
    case Op::SwiGlu: return run_swiglu(c, t);
    case Op::Resize: return run_resize(c, t);
    }
    fail_as(ErrorKind::Internal, "internal error: unknown op %d", int(t->op));
}

void CudaBackend::compute(Graph& g, const ComputeOptions& opt) {
    Impl& m = *impl_;
    DD_CUDA_CHECK(cudaSetDevice(m.device));
    DD_CUDA_CHECK(cudaStreamSynchronize(m.stream));  // a cancelled run may still be queued
    m.fused = find_fusions(g.schedule(), g.size(), cuda_fusable, kMaxFusedSteps);
    const MemoryPlan plan = plan_memory(g, m.fused.storage_of);
    arena_bytes_ = plan.arena_bytes;
    naive_bytes_ = plan.naive_bytes;
    m.graph = &g;
    m.addr.assign(g.size(), nullptr);
    m.table_off.assign(g.size(), 0);

    // Leaves: weights from the cache, graph-owned inputs packed into one upload.
    std::vector<std::pair<const Tensor*, size_t>> owned;  // with its offset in the input buffer
    std::vector<bool> seen(g.size(), false);
    size_t owned_bytes = 0;
    std::vector<unsigned char> blob;
    for (Tensor* t : plan.order) {
        for (Tensor* s : t->src) {
            if (!s || s->op != Op::Leaf || m.addr[size_t(s->id)] || seen[size_t(s->id)]) continue;
            if (!s->data) fail("tensor '%s' (input of '%s') has no data", s->name.c_str(), t->name.c_str());
            if (s->graph_owned) {
                seen[size_t(s->id)] = true;
                owned.push_back({s, owned_bytes});
                owned_bytes += align256(s->nbytes());
            } else {
                m.addr[size_t(s->id)] = m.upload_weight(s);
            }
        }
        switch (t->op) {
        case Op::Attention: m.table_off[size_t(t->id)] = prepare_attention(t, blob); break;
        case Op::Rope2d: m.table_off[size_t(t->id)] = prepare_rope(t, blob); break;
        case Op::Resize: m.table_off[size_t(t->id)] = prepare_resize(t, blob); break;
        default: break;
        }
    }
    if (owned_bytes) {
        char* base = m.inputs.get(owned_bytes, m.stream);
        for (auto [s, off] : owned) {
            m.addr[size_t(s->id)] = base + off;
            DD_CUDA_CHECK(cudaMemcpyAsync(base + off, s->data, s->nbytes(), cudaMemcpyHostToDevice, m.stream));
        }
    }
    const unsigned char* dtables = nullptr;
    if (!blob.empty()) {
        char* d = m.tables.get(blob.size(), m.stream);
        DD_CUDA_CHECK(cudaMemcpyAsync(d, blob.data(), blob.size(), cudaMemcpyHostToDevice, m.stream));
        dtables = reinterpret_cast<unsigned char*>(d);
    }
    char* arena = plan.arena_bytes ? m.arena.get(plan.arena_bytes, m.stream) : nullptr;
    for (Tensor* t : plan.order)
        if (t->op != Op::View) m.addr[size_t(t->id)] = arena + plan.offset[size_t(t->id)];
    for (Tensor* t : plan.order)
        if (t->op == Op::View) {
            char* root = m.addr[size_t(t->view_src->id)];
            if (!root) fail("tensor '%s' (viewed by '%s') has no data", t->view_src->name.c_str(), t->name.c_str());
            m.addr[size_t(t->id)] = root + t->view_offset;
        }

    Ctx c;
    c.stream = m.stream;
    c.blas = m.blas;
    c.lt = m.lt.get();
    c.precision = m.precision;
    c.addr = &m.addr;
    c.table_off = &m.table_off;
    c.tables = dtables;
    c.converted = &m.converted;

    stats_.clear();
    stage_stats_.clear();
    node_times_.clear();
    for (const std::string& s : g.stages()) stage_stats_.push_back(StageStats{s});
    const int total = int(plan.order.size());
    if (opt.profile) {
        while (int(m.events.size()) < total + 1) {
            cudaEvent_t e;
            DD_CUDA_CHECK(cudaEventCreate(&e));
            m.events.push_back(e);
        }
        DD_CUDA_CHECK(cudaEventRecord(m.events[0], m.stream));
    }
    const uint64_t key = opt.profile || !m.graphs_enabled ? 0 : m.launch_key(plan, dtables);
    bool eager = false;
    if (key && key == m.exec_key) {  // the same launches as the captured graph: replay it
        DD_CUDA_CHECK(cudaGraphLaunch(m.exec, m.stream));
        ++m.replays;
        if (opt.progress && total && !opt.progress(total, total, plan.order.back()->stage))
            fail_as(ErrorKind::Cancelled, "cancelled");
    } else if (key && key == m.last_key && key != m.failed_key) {
        // Second complete run of the same launches: every weight is converted, every plan and
        // kernel made, so nothing the capture records allocates. Capture, then launch.
        m.last_key = 0;
        m.capture_and_launch(plan, c, opt, key);
    } else {
        m.last_key = 0;  // set only once this run has finished (a cancelled one set up less)
        m.launch_nodes(plan, c, opt);
        eager = true;
    }
    DD_CUDA_CHECK(cudaStreamSynchronize(m.stream));
    DD_CUDA_CHECK(cudaGetLastError());
    if (eager) m.last_key = key;

    if (opt.profile) {
        std::vector<int> slot(int(Op::Resize) + 1, -1);
        for (int i = 0; i < total; ++i) {
            const Tensor* t = plan.order[size_t(i)];
            if (m.fused.storage_of[size_t(t->id)]) continue;  // its time is its producer's
            float ms = 0;
            DD_CUDA_CHECK(cudaEventElapsedTime(&ms, m.events[size_t(i)], m.events[size_t(i) + 1]));
            const double sec = double(ms) * 1e-3;
            int& k = slot[int(t->op)];
            if (k < 0) {
                k = int(stats_.size());
                stats_.push_back(OpStats{t->op});
            }
            stats_[size_t(k)].count++;
            stats_[size_t(k)].seconds += sec;
            stats_[size_t(k)].flops += node_flops(t);
            stage_stats_[size_t(t->stage)].seconds += sec;
            stage_stats_[size_t(t->stage)].flops += node_flops(t);
            if (t->op != Op::View) node_times_.push_back(NodeTime{t, sec});
        }
    }
}

void CudaBackend::read(const Tensor* t, void* dst) const {
    const Impl& m = *impl_;
    if (t->op == Op::Leaf) {  // host bytes are the truth for leaves
        if (!t->data) fail("tensor '%s' has no data", t->name.c_str());
        if (t->is_contiguous()) std::memcpy(dst, t->data, t->nbytes());
        else if (t->type == DType::F32) cpu::copy_strided_f32(t, static_cast<float*>(dst));
        else fail("read: strided tensor '%s' must be f32", t->name.c_str());
        return;
    }
    if (t->graph != m.graph || size_t(t->id) >= m.addr.size() || !m.addr[size_t(t->id)])
        fail("tensor '%s' has not been computed by this backend", t->name.c_str());
    DD_CUDA_CHECK(cudaSetDevice(m.device));
    DD_CUDA_CHECK(cudaStreamSynchronize(m.stream));
    char* src = m.addr[size_t(t->id)];
    if (t->is_contiguous()) {
        DD_CUDA_CHECK(cudaMemcpy(dst, src, t->nbytes(), cudaMemcpyDeviceToHost));
        return;
    }
    if (t->type != DType::F32) fail("read: strided tensor '%s' must be f32", t->name.c_str());
    DevT d;
    d.p = src;
    for (int i = 0; i < 4; ++i) {
        d.ne[i] = t->ne[i];
        d.nb[i] = int64_t(t->nb[i]);
    }
    Scratch packed(m.stream, size_t(t->nelements()) * sizeof(float));
    copy_strided(m.stream, d, packed.as<float>());
    DD_CUDA_CHECK(cudaMemcpyAsync(dst, packed.as<float>(), size_t(t->nelements()) * sizeof(float),
                                  cudaMemcpyDeviceToHost, m.stream));
    DD_CUDA_CHECK(cudaStreamSynchronize(m.stream));
}

std::unique_ptr<Backend> make_cuda_backend(const std::string& name, int device) {
    Precision p = Precision::F32;
    if (name == "cuda" || name == "cuda:f32") p = Precision::F32;
    else if (name == "cuda:bf16") p = Precision::BF16;
    else if (name == "cuda:f16") p = Precision::F16;
    else fail_as(ErrorKind::Backend, "unknown backend '%s' (cuda precisions: cuda, cuda:f32, cuda:bf16, cuda:f16)", name.c_str());
    return std::make_unique<CudaBackend>(p, device);
}

} // namespace dd::cuda
