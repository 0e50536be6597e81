// Type conversions feeding the GEMMs: weights of any DType (ggml block layouts of quant.h)
// dequantized to F32/BF16/F16 exactly as quant.cpp does it, activations rounded to 16 bits,
// and the bias add that follows a GEMM.
#include <cuda_bf16.h>
#include <cuda_fp16.h>

#include "ops.cuh"

namespace dd::cuda {
namespace {

__device__ __forceinline__ float half_bits(uint16_t h) { return __half2float(__ushort_as_half(h)); }
__device__ __forceinline__ float bf16_bits(uint16_t h) { return __uint_as_float(uint32_t(h) << 16); }
// Block headers sit at odd addresses (18-, 22-byte blocks): read them byte by byte.
__device__ __forceinline__ uint16_t ld_u16(const unsigned char* p) { return uint16_t(p[0] | (p[1] << 8)); }
__device__ __forceinline__ uint32_t ld_u32(const unsigned char* p) {
    return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}

template <class T> __device__ __forceinline__ T from_float(float v);
template <> __device__ __forceinline__ float from_float<float>(float v) { return v; }
template <> __device__ __forceinline__ __half from_float<__half>(float v) { return __float2half_rn(v); }
template <> __device__ __forceinline__ __nv_bfloat16 from_float<__nv_bfloat16>(float v) { return __float2bfloat16_rn(v); }

// Sub-block scale and min j of a Q4_K/Q5_K super-block (quant_k.cpp: unpack_scale_min).
__device__ __forceinline__ void scale_min_k4(int j, const unsigned char* q, int& sc, int& m) {
    if (j < 4) {
        sc = q[j] & 63;
        m = q[j + 4] & 63;
    } else {
        sc = (q[j + 4] & 0xF) | ((q[j - 4] >> 6) << 4);
        m = (q[j + 4] >> 4) | ((q[j] >> 6) << 4);
    }
}

// Element c of a K-quant row (super-blocks of 256), as quant_k.cpp dequantizes it.
__device__ float weight_at_k(const unsigned char* row, DType type, int64_t c) {
    const int e = int(c % 256);
    if (type == DType::Q6_K) {
        const unsigned char* b = row + (c / 256) * 210;
        const int h = e / 128, quarter = (e % 128) / 32, l = e % 32;
        const unsigned char* ql = b + 64 * h;
        const unsigned char* qh = b + 128 + 32 * h;
        const signed char sc = static_cast<signed char>(b[192 + 8 * h + l / 16 + 2 * quarter]);
        const int lo = quarter & 1 ? ql[l + 32] : ql[l];
        const int q = ((quarter < 2 ? lo & 0xF : lo >> 4) | (((qh[l] >> (2 * quarter)) & 3) << 4)) - 32;
        return __fmul_rn(__fmul_rn(half_bits(ld_u16(b + 208)), float(sc)), float(q));
    }
    const size_t bytes = type == DType::Q4_K ? 144 : 176;
    const unsigned char* b = row + (c / 256) * bytes;
    const int g = e / 64, hi = (e % 64) / 32, l = e % 32;
    int sc, m;
    scale_min_k4(2 * g + hi, b + 4, sc, m);
    const float d1 = __fmul_rn(half_bits(ld_u16(b)), float(sc)), m1 = __fmul_rn(half_bits(ld_u16(b + 2)), float(m));
    const unsigned char* qs = b + (type == DType::Q4_K ? 16 : 48) + 32 * g;
    int q = hi ? qs[l] >> 4 : qs[l] & 0xF;
    if (type == DType::Q5_K && (b[16 + l] & (1u << (2 * g + hi)))) q += 16;
    return __fsub_rn(__fmul_rn(d1, float(q)), m1);
}

// Element c of a weight row of type `type`. Products and sums are rounded separately (no FMA),
// as the scalar reference does.
__device__ float weight_at(const unsigned char* row, int type, int64_t c) {
    const int j = int(c % 32);
    switch (DType(type)) {
    case DType::Q4_K:
    case DType::Q5_K:
    case DType::Q6_K: return weight_at_k(row, DType(type), c);
    case DType::F32: return reinterpret_cast<const float*>(row)[c];
    case DType::F16: return half_bits(reinterpret_cast<const uint16_t*>(row)[c]);
    case DType::BF16: return bf16_bits(reinterpret_cast<const uint16_t*>(row)[c]);
    case DType::Q4_0: {
        const unsigned char* b = row + (c / 32) * 18;
        const int q = j < 16 ? (b[2 + j] & 0xf) : (b[2 + j - 16] >> 4);
        return float(q - 8) * half_bits(ld_u16(b));
    }
    case DType::Q4_1: {
        const unsigned char* b = row + (c / 32) * 20;
        const int q = j < 16 ? (b[4 + j] & 0xf) : (b[4 + j - 16] >> 4);
        return __fadd_rn(__fmul_rn(float(q), half_bits(ld_u16(b))), half_bits(ld_u16(b + 2)));
    }
    case DType::Q5_0: {
        const unsigned char* b = row + (c / 32) * 22;
        const uint32_t qh = ld_u32(b + 2);
        const int lo = j < 16 ? (b[6 + j] & 0xf) : (b[6 + j - 16] >> 4);
        const int q = lo | int((qh >> j) & 1) << 4;
        return float(q - 16) * half_bits(ld_u16(b));
    }
    case DType::Q5_1: {
        const unsigned char* b = row + (c / 32) * 24;
        const uint32_t qh = ld_u32(b + 4);
        const int lo = j < 16 ? (b[8 + j] & 0xf) : (b[8 + j - 16] >> 4);
        const int q = lo | int((qh >> j) & 1) << 4;
        return __fadd_rn(__fmul_rn(float(q), half_bits(ld_u16(b))), half_bits(ld_u16(b + 2)));
    }
    case DType::Q8_0: {
        const unsigned char* b = row + (c / 32) * 34;
        return float(int8_t(b[2 + j])) * half_bits(ld_u16(b));
    }
    default: return __int_as_float(0x7fc00000);  // unreachable: the host checks the type
    }
}

template <class T>
__global__ void k_dequant(const unsigned char* w, int type, int64_t rows, int64_t k, int64_t row_bytes, T* out) {
    const int64_t n = rows * k;
    for (int64_t i = blockIdx.x * int64_t(blockDim.x) + threadIdx.x; i < n; i += int64_t(gridDim.x) * blockDim.x) {
        const int64_t r = i / k, col = i - r * k;
        out[i] = from_float<T>(weight_at(w + r * row_bytes, type, col));
    }
}

template <class T>
__global__ void k_convert_rows(const float* x, int64_t ld, int64_t rows, int64_t k, T* out) {
    const int64_t n = rows * k;
    for (int64_t i = blockIdx.x * int64_t(blockDim.x) + threadIdx.x; i < n; i += int64_t(gridDim.x) * blockDim.x) {
        const int64_t r = i / k, col = i - r * k;
        out[i] = from_float<T>(x[r * ld + col]);
    }
}

unsigned grid_capped(int64_t n) {
    const unsigned g = grid_for(n, 256);
    return g > 65536u * 8 ? 65536u * 8 : g;
}

} // namespace

GemmType gemm_type(Precision p) {
    switch (p) {
    case Precision::BF16: return GemmType::BF16;
    case Precision::F16: return GemmType::F16;
    default: return GemmType::F32;
    }
}

size_t gemm_type_bytes(GemmType g) { return g == GemmType::F32 ? 4 : 2; }

namespace {

void convert_weight(cudaStream_t s, const void* w, DType wtype, int64_t rows, int64_t k, GemmType g, void* dst) {
    const auto* src = static_cast<const unsigned char*>(w);
    const int64_t rb = int64_t(dtype_row_bytes(wtype, k));
    const unsigned grid = grid_capped(rows * k);
    switch (g) {
    case GemmType::F32: k_dequant<<<grid, 256, 0, s>>>(src, int(wtype), rows, k, rb, static_cast<float*>(dst)); break;
    case GemmType::BF16: k_dequant<<<grid, 256, 0, s>>>(src, int(wtype), rows, k, rb, static_cast<__nv_bfloat16*>(dst)); break;
    case GemmType::F16: k_dequant<<<grid, 256, 0, s>>>(src, int(wtype), rows, k, rb, static_cast<__half*>(dst)); break;
    }
    DD_CUDA_LAUNCHED();
}

} // namespace

const void* weight_operand(Ctx& c, const Tensor* w, int64_t rows, int64_t k, GemmType g,
                           std::unique_ptr<Scratch>& keep) {
    const DType wtype = w->type;
    const void* dev = c.ptr(w);
    if ((wtype == DType::F32 && g == GemmType::F32) || (wtype == DType::BF16 && g == GemmType::BF16) ||
        (wtype == DType::F16 && g == GemmType::F16))
        return dev;
    const size_t bytes = size_t(rows * k) * gemm_type_bytes(g);
    if (c.converted && w->op == Op::Leaf && !w->graph_owned) {
        if (void* done = c.converted->find(dev, int(g))) return done;
        void* copy = c.converted->add(dev, int(g), bytes, w->name.c_str());
        convert_weight(c.stream, dev, wtype, rows, k, g, copy);
        return copy;
    }
    keep = std::make_unique<Scratch>(c.stream, bytes);
    convert_weight(c.stream, dev, wtype, rows, k, g, keep->as<void>());
    return keep->as<void>();
}

ConvertedWeights::~ConvertedWeights() {
    for (auto& [dev, list] : by_dev_)
        for (const Entry& e : list) cudaFree(e.copy);
}

void* ConvertedWeights::find(const void* dev, int g) const {
    auto it = by_dev_.find(dev);
    if (it == by_dev_.end()) return nullptr;
    for (const Entry& e : it->second)
        if (e.g == g) return e.copy;
    return nullptr;
}

void* ConvertedWeights::add(const void* dev, int g, size_t bytes, const char* name) {
    void* copy = nullptr;
    if (cudaMalloc(&copy, bytes ? bytes : 1) != cudaSuccess) {
        cudaGetLastError();
        fail_as(ErrorKind::Backend, "CUDA: out of device memory converting weight '%s' (%zu bytes; %.2f GB of converted weights cached)",
                name, bytes, double(bytes_) / 1e9);
    }
    by_dev_[dev].push_back(Entry{g, copy, bytes});
    bytes_ += bytes;
    return copy;
}

void ConvertedWeights::drop(const void* dev) {
    auto it = by_dev_.find(dev);
    if (it == by_dev_.end()) return;
    for (const Entry& e : it->second) {
        cudaFree(e.copy);
        bytes_ -= e.bytes;
    }
    by_dev_.erase(it);
}

void convert_rows(cudaStream_t s, const float* x, int64_t ld, int64_t rows, int64_t k, GemmType g, void* dst) {
    const unsigned grid = grid_capped(rows * k);
    switch (g) {
    case GemmType::F32: k_convert_rows<<<grid, 256, 0, s>>>(x, ld, rows, k, static_cast<float*>(dst)); break;
    case GemmType::BF16: k_convert_rows<<<grid, 256, 0, s>>>(x, ld, rows, k, static_cast<__nv_bfloat16*>(dst)); break;
    case GemmType::F16: k_convert_rows<<<grid, 256, 0, s>>>(x, ld, rows, k, static_cast<__half*>(dst)); break;
    }
    DD_CUDA_LAUNCHED();
}

} // namespace dd::cuda
