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
//      strided rows of x and y, several row blocks and column chunks; and a grid of M and N
//      around every kernel's register tile (AVX2 3 x 16, AVX-512 6 x 32 in groups of 16, NEON
//      4 x 8, scalar 4 x 8), so every row-tail instantiation and column mask is run;
//  (d) raw random codes (every code value, Q8_0's -128 included, which quantize_row never
//      writes), for the signed / offset paths.
// Paths: every ISA this machine has; on AVX-512 both the VNNI kernel (vpdpbusd, if the CPU has
// VNNI) and the AVX-512BW one. Paths the CPU lacks are reported (MESSAGE) as not tested.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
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

// Weight rows of random bytes (every code value appears), with the fp16 scale fields set to
// finite values of either sign.
kt::Weights raw_weights(std::mt19937& rng, DType type, int64_t rows, int64_t cols) {
    kt::Weights w{type, rows, cols, {}, {}};
    const size_t rb = dtype_row_bytes(type, cols), bb = dtype_traits(type).block_bytes;
    w.bytes.resize(rb * size_t(rows) + 1);
    std::uniform_int_distribution<int> byte(0, 255);
    for (auto& b : w.bytes) b = static_cast<unsigned char>(byte(rng));
    std::vector<size_t> fp16;  // offsets of the fp16 fields in a block
    switch (type) {
    case DType::Q6_K: fp16 = {offsetof(BlockQ6_K, d)}; break;
    case DType::Q4_0: case DType::Q5_0: case DType::Q8_0: fp16 = {0}; break;
    default: fp16 = {0, 2}; break;  // d and m / dmin
    }
    std::uniform_real_distribution<float> scale(-0.02f, 0.02f);
    for (size_t b = 0; b + bb <= rb * size_t(rows); b += bb)
        for (size_t off : fp16) {
            const uint16_t h = fp32_to_fp16(scale(rng));
            std::memcpy(&w.bytes[b + off], &h, 2);
        }
    w.values.resize(size_t(rows * cols));
    for (int64_t r = 0; r < rows; ++r)
        dequantize_row(type, &w.bytes[size_t(r) * rb], &w.values[size_t(r * cols)], cols);
    return w;
}

void check(std::mt19937& rng, DType type, const Shape& s, bool raw = false) {
    const int64_t ldx = s.K + s.ldx_extra, ldy = s.N + s.ldy_extra;
    const std::vector<float> x = kt::random_floats(rng, size_t(s.M * ldx));
    const std::vector<float> bias = kt::random_floats(rng, size_t(s.N));
    const kt::Weights w = raw ? raw_weights(rng, type, s.N, s.K) : kt::make_weights(rng, type, s.N, s.K);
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
                              dtype_name(type) + (raw ? " (raw codes)" : "") + " isa " +
                              cpu::isa_name(cpu::active_isa()) + " kernel " + cpu::int8_kernel_name() +
                              " threads " + std::to_string(cpu::threads());
    const double ea = kt::worst_relative_error(got, want, scale);
    CHECK_MESSAGE(ea <= 1e-5, where << ": (a) vs double of quantized operands " << ea);
    CHECK_MESSAGE(worst_b <= 1.0, where << ": (b) vs dequantize-then-f32, share of the bound " << worst_b);
    const double rms = std::sqrt(sq_diff / std::max(sq_out, 1e-30));
    // A statistic: meaningful over many outputs only (a handful can pass 1 % by chance; the
    // rigorous bound above holds for every one).
    if (s.M * s.N >= 64) CHECK_MESSAGE(rms <= 0.01, where << ": (b) RMS difference / RMS output " << rms);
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

// Says which kernels this machine cannot test (doctest MESSAGE: shown, not a failure).
void report_untested() {
    if (!cpu::isa_supported(cpu::Isa::Avx512))
        MESSAGE("no AVX-512 on this CPU: the avx512-vnni and avx512bw int8 kernels are NOT tested here");
    else if (!cpu::vnni_supported())
        MESSAGE("no AVX-512 VNNI on this CPU: the avx512-vnni int8 kernel is NOT tested here");
}

// Selects path p and checks that matmul runs the kernel it stands for.
void use_checked(const kt::Int8Path& p) {
    kt::use(p);
    REQUIRE_MESSAGE(std::string(cpu::int8_kernel_name()) == p.kernel,
                    "isa " << std::string(cpu::isa_name(p.isa)) << " runs " << std::string(cpu::int8_kernel_name()) << ", want " << std::string(p.kernel));
}

// Runs fn with every int8 kernel the CPU has, on 1 and 2 threads.
template <class F>
void for_every_kernel_and_threads(F fn) {
    for (const kt::Int8Path& p : kt::available_int8_paths()) {
        use_checked(p);
        for (int nth : {1, 2}) {
            cpu::set_threads(nth);
            fn();
        }
    }
}

} // namespace

TEST_CASE("int8 matmul: every block type and path against both references, odd shapes") {
    PathGuard guard;
    report_untested();
    for_every_kernel_and_threads([] {
        std::mt19937 rng(4242);
        for (DType t : kTypes)
            for (const Shape& s : shapes_for(t)) check(rng, t, s);
    });
}

TEST_CASE("int8 matmul: M and N around every register tile's edges") {
    PathGuard guard;
    report_untested();
    // Q8_0 (signed codes), Q4_1 (unsigned, sub-blocks of 32), Q6_K (sub-blocks of 16): the three
    // instantiations of every kernel.
    const DType types[] = {DType::Q8_0, DType::Q4_1, DType::Q6_K};
    const int64_t ms[] = {1, 2, 3, 4, 5, 6, 7, 11, 12, 13, 63, 64, 65, 71};
    const int64_t ns[] = {1, 7, 8, 9, 15, 16, 17, 31, 32, 33, 47, 48, 49, 63, 64, 65, 255, 257};
    for (const kt::Int8Path& p : kt::available_int8_paths()) {
        use_checked(p);
        cpu::set_threads(1);
        std::mt19937 rng(99);
        for (DType t : types) {
            const int64_t b = kt::block_of(t) == 256 ? 256 : 32;
            for (int64_t m : ms)
                for (int64_t n : ns) {
                    if (m > 13 && n < 255 && n != 33) continue;  // row blocks: a few columns suffice
                    check(rng, t, {m, n, t == DType::Q6_K ? b : 2 * b, int(m % 3), int(n % 2)});
                }
        }
    }
}

TEST_CASE("int8 matmul: raw random codes, every code value (Q8_0's -128 too)") {
    PathGuard guard;
    report_untested();
    for_every_kernel_and_threads([] {
        std::mt19937 rng(31337);
        for (DType t : kTypes) {
            const int64_t b = kt::block_of(t) == 256 ? 256 : 32;
            check(rng, t, {13, 45, 4 * b, 1, 0}, true);
            check(rng, t, {7, 33, b, 0, 3}, true);
        }
    });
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
    for (const kt::Int8Path& p : kt::available_int8_paths()) {
        use_checked(p);
        for (DType t : kTypes) {
            const kt::Weights w = kt::make_weights(rng, t, N, K);
            std::vector<float> ya(size_t(M * N)), yi(size_t(M * N));
            cpu::set_weight_path(cpu::WeightPath::Auto);
            const bool int8 = cpu::int8_matmul_used(t, M);
            cpu::matmul(M, N, K, x.data(), K, w.bytes.data(), t, nullptr, ya.data(), N);
            cpu::set_weight_path(int8 ? cpu::WeightPath::Int8 : cpu::WeightPath::Dequant);
            cpu::matmul(M, N, K, x.data(), K, w.bytes.data(), t, nullptr, yi.data(), N);
            CHECK_MESSAGE(ya == yi, std::string(dtype_name(t)) << " kernel " << p.kernel);
        }
    }
}

TEST_CASE("int8 matmul: the Auto rule per ISA (docs/quantization.md, Kernels)") {
    PathGuard guard;
    cpu::set_weight_path(cpu::WeightPath::Auto);
    for (const kt::Int8Path& p : kt::available_int8_paths()) {
        use_checked(p);
        // AVX2: measured faster for every block type; elsewhere (AVX-512 not yet measured on
        // hardware) the f32 path. Never below 8 rows, never for float types.
        const bool want = p.isa == cpu::Isa::Avx2;
        for (DType t : kTypes) {
            CHECK_MESSAGE(cpu::int8_matmul_used(t, 64) == want, dtype_name(t) << " kernel " << p.kernel);
            CHECK(!cpu::int8_matmul_used(t, 7));
        }
        CHECK(!cpu::int8_matmul_used(DType::F16, 64));
        cpu::set_weight_path(cpu::WeightPath::Int8);
        CHECK(cpu::int8_matmul_used(DType::Q4_K, 1));
        cpu::set_weight_path(cpu::WeightPath::Dequant);
        CHECK(!cpu::int8_matmul_used(DType::Q4_K, 64));
        cpu::set_weight_path(cpu::WeightPath::Auto);
    }
}

TEST_CASE("int8 matmul: VNNI switch and DD_ISA-style capping") {
    kt::CpuStateGuard guard;
    if (cpu::vnni_supported()) {
        cpu::set_vnni(true);
        cpu::set_isa(cpu::Isa::Avx512);
        CHECK(cpu::vnni_active());
        CHECK(std::string(cpu::int8_kernel_name()) == "avx512-vnni");
        cpu::set_isa(cpu::Isa::Avx2);  // a cap below AVX-512 turns VNNI off with it
        CHECK(!cpu::vnni_active());
        CHECK(std::string(cpu::int8_kernel_name()) == "avx2");
    } else {
        CHECK_THROWS(cpu::set_vnni(true));
        CHECK(!cpu::vnni_active());
    }
    cpu::set_vnni(false);
    CHECK(!cpu::vnni_active());
    cpu::set_isa(cpu::Isa::Scalar);
    CHECK(std::string(cpu::int8_kernel_name()) == "scalar");
}
