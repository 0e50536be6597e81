// Pieces every CUDA op file shares: error checks, the device view of a tensor, stream-ordered
// scratch memory and the per-compute context the node runners receive.
#pragma once
#include <cublasLt.h>
#include <cublas_v2.h>
#include <cuda_runtime.h>

#include <cstdint>
#include <unordered_map>
#include <vector>

#include "../error.h"
#include "../tensor.h"
#include "cuda_backend.h"

namespace dd::cuda {

[[noreturn]] void cuda_fail(cudaError_t e, const char* what, const char* file, int line);
[[noreturn]] void cublas_fail(cublasStatus_t s, const char* what, const char* file, int line);

#define DD_CUDA_CHECK(call)                                                          \
    do {                                                                             \
        cudaError_t e_ = (call);                                                     \
        if (e_ != cudaSuccess) ::dd::cuda::cuda_fail(e_, #call, __FILE__, __LINE__); \
    } while (0)
#define DD_CUBLAS_CHECK(call)                                                                  \
    do {                                                                                       \
        cublasStatus_t s_ = (call);                                                            \
        if (s_ != CUBLAS_STATUS_SUCCESS) ::dd::cuda::cublas_fail(s_, #call, __FILE__, __LINE__); \
    } while (0)
// After a launch: catches bad configurations at once (faults surface at the next sync).
#define DD_CUDA_LAUNCHED() DD_CUDA_CHECK(cudaGetLastError())

// A tensor as kernels see it: base address, sizes, byte strides.
struct DevT {
    char* p;
    int64_t ne[4];
    int64_t nb[4];
};

// Offset in bytes of element (i0, i1, i2, i3).
__device__ __forceinline__ int64_t dev_off(const DevT& t, int64_t i0, int64_t i1, int64_t i2, int64_t i3) {
    return i0 * t.nb[0] + i1 * t.nb[1] + i2 * t.nb[2] + i3 * t.nb[3];
}
__device__ __forceinline__ float dev_ld(const DevT& t, int64_t i0, int64_t i1, int64_t i2, int64_t i3) {
    return *reinterpret_cast<const float*>(t.p + dev_off(t, i0, i1, i2, i3));
}

// Splits a flat index of a packed (n0, n1, n2, *) shape into its four coordinates. I is the
// index type of the division: the elementwise kernels run with uint32_t whenever the tensor has
// fewer than 2^31 elements (a 64-bit division costs several times a 32-bit one).
template <class I>
__device__ __forceinline__ void unravel(I i, const int64_t ne[4], int64_t& i0, int64_t& i1, int64_t& i2, int64_t& i3) {
    const I n0 = I(ne[0]), n1 = I(ne[1]), n2 = I(ne[2]);
    i0 = int64_t(i % n0);
    i /= n0;
    i1 = int64_t(i % n1);
    i /= n1;
    i2 = int64_t(i % n2);
    i3 = int64_t(i / n2);
}

// Row r (0 <= r < n1 · n2 · n3) of a (n0, n1, n2, n3) shape as its coordinates (i1, i2, i3):
// the row kernels (one warp per row, lanes along dimension 0) divide once per row, not per
// element.
__device__ __forceinline__ void row_coords(uint32_t r, uint32_t n1, uint32_t n2, int64_t& i1, int64_t& i2,
                                           int64_t& i3) {
    const uint32_t q = r / n1;
    i1 = r - q * n1;
    i2 = q % n2;
    i3 = q / n2;
}

// Whether flat indices of n elements fit the 32-bit kernels.
inline bool fits_u32(int64_t n) { return n < (int64_t(1) << 31); }

inline unsigned grid_for(int64_t n, int block) {
    const int64_t g = (n + block - 1) / block;
    return unsigned(g < 1 ? 1 : (g > 0x7fffffff ? 0x7fffffff : g));
}

// Launch of a warp-per-row kernel over node t's rows (t->nrows()): blocks of kRowBlock threads
// (8 rows), at most 2^19 blocks (the kernels loop over the rest). Row indices are 32-bit.
constexpr int kRowBlock = 256;
inline unsigned row_grid(const Tensor* t, const char* op) {
    const int64_t rows = t->nrows();
    if (!fits_u32(rows))
        fail_as(ErrorKind::Backend, "CUDA %s '%s': %lld rows exceed the kernel's 2^31", op, t->name.c_str(),
                (long long)rows);
    const unsigned g = grid_for(rows, kRowBlock / 32);
    return g < 65536u * 8 ? g : 65536u * 8;
}

// Device memory from the stream-ordered pool, freed (back to the pool) in stream order, so a
// buffer may be dropped while kernels that use it are still queued.
class Scratch {
public:
    Scratch(cudaStream_t s, size_t bytes) : s_(s) {
        if (bytes) DD_CUDA_CHECK(cudaMallocAsync(&p_, bytes, s));
    }
    ~Scratch() {
        if (p_) cudaFreeAsync(p_, s_);
    }
    Scratch(const Scratch&) = delete;
    Scratch& operator=(const Scratch&) = delete;
    template <class T>
    T* as() const { return static_cast<T*>(p_); }

private:
    cudaStream_t s_;
    void* p_ = nullptr;
};

// Bytes one op may take from the scratch pool at once; ops chunk their work to stay inside.
constexpr size_t kScratchBudget = size_t(256) << 20;

// Device copies of model weights converted to a GEMM operand type (16-bit, or F32 from a block
// quantization), made once and kept, so repeated computes convert nothing. Keyed by the
// weight's device copy and the target type.
class ConvertedWeights {
public:
    ConvertedWeights() = default;
    ConvertedWeights(const ConvertedWeights&) = delete;
    ConvertedWeights& operator=(const ConvertedWeights&) = delete;
    ~ConvertedWeights();
    // The copy of `dev` as type `g` (an enum value), or null.
    void* find(const void* dev, int g) const;
    // Allocates room for a new copy (fails with a clear message when the device is full).
    void* add(const void* dev, int g, size_t bytes, const char* name);
    // Forgets (and frees) every copy of `dev`, whose memory is being given back.
    void drop(const void* dev);
    size_t bytes() const { return bytes_; }

private:
    struct Entry { int g; void* copy; size_t bytes; };
    std::unordered_map<const void*, std::vector<Entry>> by_dev_;
    size_t bytes_ = 0;
};

// A cuBLASLt matmul set up for one shape: y = Aᵀ·B + bias, 16-bit A/B, F32 y.
struct LtPlan {
    cublasLtMatmulDesc_t op = nullptr;
    cublasLtMatrixLayout_t a = nullptr, b = nullptr, d = nullptr;
    cublasLtMatmulAlgo_t algo{};
    bool usable = false;  // the heuristic found an algorithm
};

// The cuBLASLt handle, its workspace and the plans by shape (made on first use, kept).
class LtPlans {
public:
    LtPlans(void* workspace, size_t workspace_bytes);
    ~LtPlans();
    LtPlans(const LtPlans&) = delete;
    LtPlans& operator=(const LtPlans&) = delete;
    // align: the largest power of two (<= 256) that divides the addresses of A, B and Y; the
    // heuristic is told it, since its default assumes 256-byte operands (arena tensors and
    // views are only 4- to 64-byte aligned).
    LtPlan& plan(cudaDataType_t operand, int m, int n, int k, uint32_t align);

    cublasLtHandle_t handle = nullptr;
    void* workspace;
    size_t workspace_bytes;

private:
    struct Key {
        int type, m, n, k;
        uint32_t align;
        bool operator==(const Key& o) const {
            return type == o.type && m == o.m && n == o.n && k == o.k && align == o.align;
        }
    };
    struct KeyHash {
        size_t operator()(const Key& x) const {
            return std::hash<int64_t>()((int64_t(x.m) * 1000003 + x.n) * 1000003 + x.k) ^ size_t(x.type) ^
                   (size_t(x.align) << 20);
        }
    };
    std::unordered_map<Key, LtPlan, KeyHash> plans_;
};

// What the node runners need: the stream, cuBLAS, device addresses and host-built tables.
struct Ctx {
    cudaStream_t stream = nullptr;
    cublasHandle_t blas = nullptr;
    LtPlans* lt = nullptr;  // cuBLASLt (16-bit GEMMs with a bias epilogue); null: plain cuBLAS
    Precision precision = Precision::F32;
    const std::vector<char*>* addr = nullptr;   // device address by tensor id
    const std::vector<size_t>* table_off = nullptr;  // by node id: offset into the table blob
    const unsigned char* tables = nullptr;      // device copy of the blob
    ConvertedWeights* converted = nullptr;      // the backend's cache of converted weights

    char* ptr(const Tensor* t) const { return (*addr)[size_t(t->id)]; }
    float* f32(const Tensor* t) const { return reinterpret_cast<float*>(ptr(t)); }
    DevT dev(const Tensor* t) const {
        DevT d;
        d.p = ptr(t);
        for (int i = 0; i < 4; ++i) {
            d.ne[i] = t->ne[i];
            d.nb[i] = int64_t(t->nb[i]);
        }
        return d;
    }
    const void* table(const Tensor* t) const { return tables + (*table_off)[size_t(t->id)]; }
};

} // namespace dd::cuda
