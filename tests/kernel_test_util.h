// Shared pieces of the matmul / convolution kernel tests: random data, weights in every dtype
// together with the floats they stand for, and the ISA paths this machine can run.
#pragma once
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "tensor/cpu/kernels.h"
#include "tensor/dtype.h"
#include "tensor/quant.h"

namespace kt {

inline std::vector<float> random_floats(std::mt19937& rng, size_t n, float lo = -1.0f, float hi = 1.0f) {
    std::uniform_real_distribution<float> d(lo, hi);
    std::vector<float> v(n);
    for (auto& x : v) x = d(rng);
    return v;
}

// Weight rows in `type` plus their exact float values (what the kernel must multiply by).
struct Weights {
    dd::DType type;
    int64_t rows, cols;
    std::vector<unsigned char> bytes;
    std::vector<float> values;  // rows x cols, dequantized
};

inline Weights make_weights(std::mt19937& rng, dd::DType type, int64_t rows, int64_t cols) {
    Weights w{type, rows, cols, {}, {}};
    const std::vector<float> src = random_floats(rng, size_t(rows * cols));
    const size_t rb = dd::dtype_row_bytes(type, cols);
    w.bytes.resize(rb * size_t(rows) + 1);  // +1: never a zero-sized buffer
    w.values.resize(size_t(rows * cols));
    for (int64_t r = 0; r < rows; ++r) {
        dd::quantize_row(type, &src[size_t(r * cols)], &w.bytes[size_t(r) * rb], cols);
        dd::dequantize_row(type, &w.bytes[size_t(r) * rb], &w.values[size_t(r * cols)], cols);
    }
    return w;
}

inline const std::vector<dd::DType>& all_weight_types() {
    static const std::vector<dd::DType> t = {dd::DType::F32,  dd::DType::F16,  dd::DType::BF16,
                                             dd::DType::Q8_0, dd::DType::Q4_0, dd::DType::Q4_1,
                                             dd::DType::Q5_0, dd::DType::Q5_1, dd::DType::Q4_K,
                                             dd::DType::Q5_K, dd::DType::Q6_K};
    return t;
}

inline int64_t block_of(dd::DType t) { return dd::dtype_traits(t).block_size; }

inline std::vector<dd::cpu::Isa> available_isas() {
    std::vector<dd::cpu::Isa> v;
    for (auto i : {dd::cpu::Isa::Scalar, dd::cpu::Isa::Avx2, dd::cpu::Isa::Avx512, dd::cpu::Isa::Neon})
        if (dd::cpu::isa_supported(i)) v.push_back(i);
    return v;
}

// Every int8 GEMM kernel this machine can run: one per ISA, and on AVX-512 both the VNNI
// kernel (where the CPU has VNNI) and the AVX-512BW one (vnni off).
struct Int8Path {
    dd::cpu::Isa isa;
    bool vnni;
    const char* kernel;  // what cpu::int8_kernel_name() must report on it
};
inline std::vector<Int8Path> available_int8_paths() {
    std::vector<Int8Path> v;
    for (dd::cpu::Isa i : available_isas()) {
        if (i == dd::cpu::Isa::Avx512) {
            if (dd::cpu::vnni_supported()) v.push_back({i, true, "avx512-vnni"});
            v.push_back({i, false, "avx512bw"});
        } else {
            v.push_back({i, false, dd::cpu::isa_name(i)});
        }
    }
    return v;
}
// Selects a path (ISA and VNNI switch).
inline void use(const Int8Path& p) {
    dd::cpu::set_isa(p.isa);
    dd::cpu::set_vnni(p.vnni);
}

// Restores the ISA, VNNI switch and thread count a test changed.
struct CpuStateGuard {
    dd::cpu::Isa isa = dd::cpu::active_isa();
    bool vnni = dd::cpu::vnni_enabled();
    int threads = dd::cpu::threads();
    dd::cpu::ConvPath conv_path = dd::cpu::conv_path();
    dd::cpu::MatmulPrecision precision = dd::cpu::matmul_precision();
    bool bf16_dot = dd::cpu::bf16_dot_enabled();
    ~CpuStateGuard() {
        dd::cpu::set_matmul_precision(precision);
        dd::cpu::set_bf16_dot(bf16_dot);
        dd::cpu::set_conv_path(conv_path);
        dd::cpu::set_isa(isa);
        dd::cpu::set_vnni(vnni);
        dd::cpu::set_threads(threads);
    }
};

// Largest |got - want| / scale over all elements, where scale is the matching entry of the
// sum of |terms| (the natural yardstick for a rounding error in a sum of products).
inline double worst_relative_error(const std::vector<float>& got, const std::vector<double>& want,
                                   const std::vector<double>& scale) {
    double worst = 0;
    for (size_t i = 0; i < got.size(); ++i) {
        const double e = std::fabs(double(got[i]) - want[i]) / std::max(scale[i], 1e-30);
        if (!(e <= worst)) worst = e;  // NaN sticks
    }
    return worst;
}

} // namespace kt
