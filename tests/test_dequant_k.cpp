// The SIMD K-quant dequantizers (tensor/cpu/dequant_k.h) against the scalar reference
// (dequantize_row), bit for bit, on every path this machine has (AVX-512, AVX2, NEON; a
// missing AVX-512 is reported by a doctest MESSAGE): random bytes for whole
// super-blocks (so every code, scale and min appears), and super-block scales forced to the
// extremes of fp16 (largest, smallest subnormal, zero, negative, infinity).
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "kernel_test_util.h"
#include "tensor/cpu/dequant_k.h"
#include "tensor/cpu/kernels.h"
#include "tensor/quant.h"

using namespace dd;

namespace {

// Equal bits, or both NaN (a NaN's payload may depend on operand order).
bool same(float a, float b) {
    if (std::isnan(a) && std::isnan(b)) return true;
    return std::memcmp(&a, &b, sizeof a) == 0;
}

// Offsets of the fp16 super-block scales in each block type.
std::vector<size_t> scale_offsets(DType t) {
    if (t == DType::Q6_K) return {offsetof(BlockQ6_K, d)};
    return {0, 2};  // d, dmin
}

void check_type(DType t, std::mt19937& rng) {
    const int64_t blocks = 64, n = blocks * QK_K;
    const size_t bytes = dtype_row_bytes(t, n), bb = dtype_traits(t).block_bytes;
    std::vector<unsigned char> src(bytes);
    std::uniform_int_distribution<int> byte(0, 255);
    for (auto& b : src) b = static_cast<unsigned char>(byte(rng));
    // Extreme super-block scales on the first blocks; the rest stay random.
    const uint16_t extremes[] = {0x7BFF, 0x0001, 0x0000, 0x8000, 0xFBFF, 0x7C00, 0x3C00, 0x0400};
    for (size_t i = 0; i < std::size(extremes); ++i)
        for (size_t off : scale_offsets(t)) std::memcpy(&src[i * bb + off], &extremes[(i + off) % std::size(extremes)], 2);
    // One block with every byte 0xFF (largest codes and sub-block scales), one all zero.
    std::memset(&src[10 * bb], 0xFF, bb);
    std::memset(&src[11 * bb], 0x00, bb);

    std::vector<float> want(static_cast<size_t>(n)), got(static_cast<size_t>(n));
    dequantize_row(t, src.data(), want.data(), n);
    cpu::dequantize_row_simd(t, src.data(), got.data(), n);
    int64_t bad = 0, first = -1;
    for (int64_t i = 0; i < n; ++i)
        if (!same(got[size_t(i)], want[size_t(i)]) && bad++ == 0) first = i;
    CHECK_MESSAGE(bad == 0, std::string(dtype_name(t)) << " isa " << std::string(cpu::isa_name(cpu::active_isa())) << ": " << bad
                                          << " values differ, first at " << first << " ("
                                          << (first >= 0 ? got[size_t(first)] : 0) << " vs "
                                          << (first >= 0 ? want[size_t(first)] : 0) << ")");
}

} // namespace

TEST_CASE("SIMD k-quant dequantizers are byte-exact with the scalar ones") {
    kt::CpuStateGuard guard;
    if (!cpu::isa_supported(cpu::Isa::Avx512))
        MESSAGE("no AVX-512 on this CPU: the AVX-512 K-quant dequantizers are NOT tested here");
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        std::mt19937 rng(2024);
        for (int rep = 0; rep < 20; ++rep)
            for (DType t : {DType::Q4_K, DType::Q5_K, DType::Q6_K}) check_type(t, rng);
    }
}

TEST_CASE("dequantize_row_simd passes other types to the scalar converters") {
    std::mt19937 rng(5);
    const std::vector<float> x = kt::random_floats(rng, 256);
    for (DType t : kt::all_weight_types()) {
        std::vector<unsigned char> q(dtype_row_bytes(t, 256));
        quantize_row(t, x.data(), q.data(), 256);
        std::vector<float> a(256), b(256);
        dequantize_row(t, q.data(), a.data(), 256);
        cpu::dequantize_row_simd(t, q.data(), b.data(), 256);
        CHECK_MESSAGE(std::memcmp(a.data(), b.data(), sizeof(float) * 256) == 0, std::string(dtype_name(t)));
    }
}
