// The int8 GEMM for quantized weights (tensor/cpu/qgemm.h), forced on, for every block type and
// every SIMD path this machine has, one and two threads:
//  (a) against a double-precision product of the quantized activations (the Q8 blocks, formed
//      here from their definition) and the dequantized weights: only f32 rounding differs,
//      1e-5 of the sum of |terms|;
//  (b) against dequantize-then-f32 (cpu::matmul through the f32 path) within the error the
//      activation quantization can cause: |x - da*qa| <= da/2 = amax_b/254 per element, so
//      |y_int8 - y_f32| <= sum_b amax_b/254 * sum_{k in b} |w_k| (+ the f32 tolerance); and the
//      RMS difference must stay below 1% of the RMS output (it is ~0.3% for uniform inputs);
//  (c) odd shapes: M = 1, M and N off the tile sizes, K of one block (32; 256 for K-quants),
//      strided rows of x and y, several row blocks and column chunks.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "kernel_test_util.h"
#include "tensor/cpu/kernels.h"
#include "tensor/cpu/qgemm.h"

using namespace dd;

namespace {

const DType kTypes[] = {DType::Q8_0, DType::Q4_0, DType::Q4_1, DType::Q5_0, DType::Q5_1,
                        DType::Q4_K, DType::Q5_K, DType::Q6_K};

struct Shape {
    int64_t M, N, K, ldx_extra, ldy_extra;
};

struct PathGuard {
    kt::CpuStateGuard cpu;
    ~PathGuard() { cpu::set_weight_path(cpu::WeightPath::Auto); }
};

// x quantized as the int8 path defines it: blocks of 32, da = amax / 127, q = round(x * (1/da))
// in f32 (halves away from zero).
std::vector<double> q8_values(const float* x, int64_t K, std::vector<double>* block_err) {
    std::vector<double> v(static_cast<size_t>(K));
    for (int64_t b = 0; b < K; b += 32) {
        float amax = 0;
        for (int k = 0; k < 32; ++k) amax = std::max(amax, std::fabs(x[b + k]));
        const float d = amax / 127.0f, id = d > 0 ? 1.0f / d : 0.0f;
        for (int k = 0; k < 32; ++k) v[size_t(b + k)] = double(d) * std::round(x[b + k] * id);
        block_err->push_back(double(amax) / 254.0 * 1.0001);  // max |x - da*qa|, plus f32 slack
    }
    return v;
}

void check(std::mt19937& rng, DType type, const Shape& s) {
    const int64_t ldx = s.K + s.ldx_extra, ldy = s.N + s.ldy_extra;
    const std::vector<float> x = kt::random_floats(rng, size_t(s.M * ldx));
    const std::vector<float> bias = kt::random_floats(rng, size_t(s.N));
    const kt::Weights w = kt::make_weights(rng, type, s.N, s.K);
    std::vector<float> y(size_t(s.M * ldy), -7.0f), yf(size_t(s.M * s.N));

    cpu::set_weight_path(cpu::WeightPath::Int8);
    cpu::matmul(s.M, s.N, s.K, x.data(), ldx, w.bytes.data(), type, bias.data(), y.data(), ldy);
    cpu::set_weight_path(cpu::WeightPath::Dequant);
    cpu::matmul(s.M, s.N, s.K, x.data(), ldx, w.values.data(), DType::F32, bias.data(), yf.data(), s.N);

    std::vector<float> got;
    std::vector<double> want, scale;
    double worst_b = 0, sq_diff = 0, sq_out = 0;
    for (int64_t m = 0; m < s.M; ++m) {
        std::vector<double> berr;
        const std::vector<double> xq = q8_values(&x[size_t(m * ldx)], s.K, &berr);
        for (int64_t n = 0; n < s.N; ++n) {
            const float* wr = &w.values[size_t(n * s.K)];
            double acc = bias[size_t(n)], mag = std::fabs(acc), bound = 0;
            for (int64_t k = 0; k < s.K; ++k) {
                acc += xq[size_t(k)] * wr[k];
                mag += std::fabs(xq[size_t(k)] * wr[k]);
                bound += berr[size_t(k / 32)] * std::fabs(wr[k]);
            }
            const float yi = y[size_t(m * ldy + n)], yfi = yf[size_t(m * s.N + n)];
            got.push_back(yi);
            want.push_back(acc);
            scale.push_back(mag);
            const double diff = std::fabs(double(yi) - yfi);
            worst_b = std::max(worst_b, diff / (bound + 1e-5 * mag + 1e-30));
            if (!(diff == diff)) worst_b = 1e30;
            sq_diff += diff * diff;
            sq_out += double(yfi) * yfi;
        }
        for (int64_t n = s.N; n < ldy; ++n)
            REQUIRE_MESSAGE(y[size_t(m * ldy + n)] == -7.0f, "wrote into the ldy padding");
    }
    const std::string where = "M " + std::to_string(s.M) + " N " + std::to_string(s.N) + " K " +
                              std::to_string(s.K) + " ldx " + std::to_string(ldx) + " " +
                              dtype_name(type) + " isa " + cpu::isa_name(cpu::active_isa()) +
                              " threads " + std::to_string(cpu::threads());
    const double ea = kt::worst_relative_error(got, want, scale);
    CHECK_MESSAGE(ea <= 1e-5, where << ": (a) vs double of quantized operands " << ea);
    CHECK_MESSAGE(worst_b <= 1.0, where << ": (b) vs dequantize-then-f32, share of the bound " << worst_b);
    const double rms = std::sqrt(sq_diff / std::max(sq_out, 1e-30));
    CHECK_MESSAGE(rms <= 0.01, where << ": (b) RMS difference / RMS output " << rms);
}

std::vector<Shape> shapes_for(DType t) {
    const int64_t b = kt::block_of(t) == 256 ? 256 : 32;  // one block of K
    return {
        {1, 8, b, 0, 0},        {1, 13, 2 * b, 3, 1},   {3, 5, b, 0, 0},
        {5, 24, 4 * b, 7, 0},   {8, 16, b, 0, 2},        {9, 33, 3 * b, 0, 0},
        {37, 70, 2 * b, 5, 3},  {130, 9, b, 0, 0},       {67, 300, 4 * b, 1, 0},
        {70, 257, 768, 0, 0},
    };
}

} // namespace

TEST_CASE("int8 matmul: every block type and path against both references, odd shapes") {
    PathGuard guard;
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        for (int nth : {1, 2}) {
            cpu::set_threads(nth);
            std::mt19937 rng(4242);
            for (DType t : kTypes)
                for (const Shape& s : shapes_for(t)) check(rng, t, s);
        }
    }
}

TEST_CASE("int8 matmul: activation quantization follows its definition") {
    std::mt19937 rng(7);
    std::vector<float> x = kt::random_floats(rng, 96, -3.0f, 3.0f);
    std::fill(x.begin() + 32, x.begin() + 64, 0.0f);  // an all-zero block: da = 0, codes 0
    x[70] = 1e30f;                                     // one huge value dominates its block
    std::vector<int8_t> q(96);
    std::vector<float> s(12);
    cpu::qgemm::quantize_row_q8(x.data(), 96, 16, q.data(), s.data());
    for (int b = 0; b < 3; ++b) {
        float amax = 0;
        for (int k = 0; k < 32; ++k) amax = std::max(amax, std::fabs(x[size_t(32 * b + k)]));
        const float d = amax / 127.0f, id = d > 0 ? 1.0f / d : 0.0f;
        for (int h = 0; h < 2; ++h) {
            int sum = 0;
            for (int k = 0; k < 16; ++k) {
                const int i = 32 * b + 16 * h + k;
                const int want = int(std::clamp(std::round(x[size_t(i)] * id), -127.0f, 127.0f));
                CHECK(int(q[size_t(i)]) == want);
                CHECK(std::abs(int(q[size_t(i)])) <= 127);
                sum += q[size_t(i)];
            }
            CHECK(s[size_t(4 * b + 2 * h)] == d);
            CHECK(s[size_t(4 * b + 2 * h + 1)] == d * float(sum));
        }
    }
}

TEST_CASE("int8 matmul: the Auto path matches the forced one where it is chosen") {
    PathGuard guard;
    std::mt19937 rng(11);
    const int64_t M = 40, N = 24, K = 256;
    const std::vector<float> x = kt::random_floats(rng, size_t(M * K));
    for (DType t : kTypes) {
        const kt::Weights w = kt::make_weights(rng, t, N, K);
        std::vector<float> ya(size_t(M * N)), yi(size_t(M * N));
        cpu::set_weight_path(cpu::WeightPath::Auto);
        const bool int8 = cpu::int8_matmul_used(t, M);
        cpu::matmul(M, N, K, x.data(), K, w.bytes.data(), t, nullptr, ya.data(), N);
        cpu::set_weight_path(int8 ? cpu::WeightPath::Int8 : cpu::WeightPath::Dequant);
        cpu::matmul(M, N, K, x.data(), K, w.bytes.data(), t, nullptr, yi.data(), N);
        CHECK_MESSAGE(ya == yi, std::string(dtype_name(t)));
    }
}
