// cpu::matmul against a double-precision reference, for every SIMD path this machine has,
// every weight type, awkward shapes and strides, and one and two threads.
#include <doctest/doctest.h>

#include <cstring>
#include <random>
#include <vector>

#include "kernel_test_util.h"
#include "tensor/cpu/gemm.h"
#include "tensor/cpu/kernels.h"
#include "tensor/error.h"

using namespace dd;

namespace {

// These tests hold the dequantize-then-f32 path to f32 accuracy; the int8 GEMM, which the Auto
// rule picks for block types (and which moves results by the activations' quantization), has
// its own tests with its own tolerances (test_matmul_int8.cpp).
const struct ForceDequantPath {
    ForceDequantPath() { cpu::set_weight_path(cpu::WeightPath::Dequant); }
} kForceDequantPath;


struct Shape {
    int64_t M, N, K, ldx_extra, ldy_extra;
    bool bias;
};

constexpr float kSentinel = -12345.0f;

// Runs one matmul and checks it. Returns the output (with sentinels in the ldy padding).
// bf16: the reference multiplies x and W rounded to bfloat16 (matmul's bf16 precision).
std::vector<float> run_and_check(std::mt19937& rng, const Shape& s, DType type, double tol,
                                 bool bf16 = false) {
    const int64_t ldx = s.K + s.ldx_extra, ldy = s.N + s.ldy_extra;
    const std::vector<float> x = kt::random_floats(rng, size_t(std::max<int64_t>(1, s.M * ldx)));
    const kt::Weights w = kt::make_weights(rng, type, s.N, s.K);
    const std::vector<float> bias = kt::random_floats(rng, size_t(s.N));
    std::vector<float> y(size_t(std::max<int64_t>(1, s.M * ldy)), kSentinel);

    cpu::matmul(s.M, s.N, s.K, x.data(), ldx, w.bytes.data(), type, s.bias ? bias.data() : nullptr,
                y.data(), ldy);

    std::vector<float> got;
    std::vector<double> want, scale;
    for (int64_t m = 0; m < s.M; ++m) {
        for (int64_t n = 0; n < s.N; ++n) {
            double acc = s.bias ? bias[size_t(n)] : 0.0, mag = std::fabs(acc);
            for (int64_t k = 0; k < s.K; ++k) {
                const float xv = x[size_t(m * ldx + k)], wv = w.values[size_t(n * s.K + k)];
                const double p = bf16 ? double(bf16_round(xv)) * bf16_round(wv) : double(xv) * wv;
                acc += p;
                mag += std::fabs(p);
            }
            got.push_back(y[size_t(m * ldy + n)]);
            want.push_back(acc);
            scale.push_back(mag);
        }
        for (int64_t n = s.N; n < ldy; ++n)
            REQUIRE_MESSAGE(y[size_t(m * ldy + n)] == kSentinel, "wrote into the ldy padding");
    }
    const double err = kt::worst_relative_error(got, want, scale);
    CHECK_MESSAGE(err <= tol, "M " << s.M << " N " << s.N << " K " << s.K << " ldx " << ldx
                                   << " ldy " << ldy << " type " << std::string(dtype_name(type)) << " isa "
                                   << std::string(cpu::isa_name(cpu::active_isa())) << " threads "
                                   << cpu::threads() << std::string(bf16 ? " bf16" : "") << ": relative error " << err);
    return y;
}

std::vector<Shape> shapes_for(std::mt19937& rng, int64_t block) {
    std::vector<Shape> v = {
        {1, 1, 1, 0, 0, true},     {1, 1, 7, 0, 0, false},    {1, 33, 5, 3, 2, true},
        {2, 3, 4, 0, 1, true},     {7, 5, 9, 1, 0, true},     {8, 1, 3, 0, 0, true},
        {9, 17, 13, 2, 5, true},   {13, 31, 1, 0, 3, true},   {14, 32, 16, 0, 0, true},
        {15, 33, 17, 1, 1, false}, {29, 65, 40, 0, 0, true},  {37, 47, 300, 5, 7, true},
        {170, 20, 33, 0, 0, true}, {10, 4700, 24, 0, 0, true}, {45, 70, 530, 0, 0, true},
    };
    std::uniform_int_distribution<int64_t> dm(1, 90), dn(1, 140), dk(1, 300), dpad(0, 6);
    for (int i = 0; i < 6; ++i) v.push_back({dm(rng), dn(rng), dk(rng), dpad(rng), dpad(rng), i % 3 != 0});
    for (auto& s : v) s.K = (s.K + block - 1) / block * block;  // block types need whole blocks
    return v;
}

} // namespace

TEST_CASE("matmul matches a double-precision reference on every path and weight type") {
    kt::CpuStateGuard guard;
    std::mt19937 rng(1234);
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        for (DType type : kt::all_weight_types()) {
            const std::vector<Shape> shapes = shapes_for(rng, kt::block_of(type));
            for (const Shape& s : shapes) {
                for (int nt : {1, 2}) {
                    cpu::set_threads(nt);
                    std::mt19937 same = rng;  // identical inputs for both thread counts
                    run_and_check(same, s, type, 1e-5);
                }
                rng.discard(1);
            }
        }
    }
}

TEST_CASE("matmul gives bit-identical results for 1 and 2 threads") {
    kt::CpuStateGuard guard;
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        for (Shape s : {Shape{3, 50, 64, 0, 0, true}, Shape{100, 90, 608, 3, 1, true}}) {
            std::mt19937 a(7), b(7);
            cpu::set_threads(1);
            const std::vector<float> y1 = run_and_check(a, s, DType::Q4_1, 1e-5);
            cpu::set_threads(2);
            const std::vector<float> y2 = run_and_check(b, s, DType::Q4_1, 1e-5);
            CHECK(std::memcmp(y1.data(), y2.data(), y1.size() * sizeof(float)) == 0);
        }
    }
}

TEST_CASE("matmul with tiny cache blocks exercises every block boundary") {
    kt::CpuStateGuard guard;
    std::mt19937 rng(99);
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        const cpu::gemm::Kernel k = cpu::gemm::active_kernel(1 << 20, DType::F32, cpu::gemm::Product::Matmul);
        // Blocks of two row panels, one k block of 32 and panels of three strips.
        cpu::gemm::override_blocking(2 * k.mr, 32, 3 * k.nr);
        // Q4_K has blocks of 256, so its k blocks are 256 even though 32 was asked for.
        for (DType type : {DType::F32, DType::Q5_1, DType::BF16, DType::Q4_K}) {
            const int64_t kb = std::max<int64_t>(32, kt::block_of(type));
            for (Shape s : {Shape{5 * k.mr + 3, 7 * k.nr + 5, 3 * kb, 1, 2, true},
                            Shape{2 * k.mr, 3 * k.nr, 2 * kb, 0, 0, false},
                            Shape{61, 10 * k.nr - 1, 3 * kb, 0, 3, true}}) {
                for (int nt : {1, 2}) {
                    cpu::set_threads(nt);
                    run_and_check(rng, s, type, 1e-5);
                }
            }
        }
        cpu::gemm::override_blocking(0, 0, 0);
    }
}

TEST_CASE("matmul under bf16 precision multiplies the bf16-rounded operands, summing in f32") {
    kt::CpuStateGuard guard;
    if (!cpu::bf16_dot_supported())
        MESSAGE("no AVX512_BF16 on this CPU: the vdpbf16ps kernel is NOT tested here (only the rounded-f32 path)");
    cpu::set_matmul_precision(cpu::MatmulPrecision::BF16);
    std::mt19937 rng(4321);
    // Every ISA with the rounded-f32 path, and on AVX512_BF16 CPUs the vdpbf16ps kernel too.
    std::vector<std::pair<cpu::Isa, bool>> paths;
    for (cpu::Isa isa : kt::available_isas()) {
        paths.push_back({isa, false});
        if (isa == cpu::Isa::Avx512 && cpu::bf16_dot_supported()) paths.push_back({isa, true});
    }
    for (auto [isa, dot] : paths) {
        cpu::set_isa(isa);
        cpu::set_bf16_dot(dot);
        const cpu::gemm::Kernel k = cpu::gemm::active_kernel(1 << 20, DType::F32, cpu::gemm::Product::Matmul);
        CHECK(k.operands == (cpu::bf16_dot_active() ? cpu::gemm::Operands::Bf16Pairs : cpu::gemm::Operands::Bf16Rounded));
        CHECK(cpu::gemm::active_kernel(1 << 20, DType::F32, cpu::gemm::Product::Conv).operands == cpu::gemm::Operands::F32);
        for (bool tiny : {false, true}) {
            // Tiny blocks: k blocks of 32 and, for odd K, a last block of odd length (its final
            // bf16 pair is padded with zero).
            if (tiny) cpu::gemm::override_blocking(2 * k.mr, 32, 3 * k.nr);
            for (DType type : {DType::F32, DType::F16, DType::BF16, DType::Q4_K}) {
                std::vector<Shape> shapes = shapes_for(rng, kt::block_of(type));
                if (kt::block_of(type) == 1)
                    for (Shape s : {Shape{1, 5, 1, 0, 0, true}, Shape{3, 40, 97, 1, 1, true},
                                    Shape{5 * k.mr + 3, 7 * k.nr + 5, 129, 0, 2, false}})
                        shapes.push_back(s);
                for (const Shape& s : shapes)
                    for (int nt : {1, 2}) {
                        cpu::set_threads(nt);
                        run_and_check(rng, s, type, 1e-5, true);
                    }
            }
            cpu::gemm::override_blocking(0, 0, 0);
        }
    }
}

TEST_CASE("matmul's bf16 precision is not the f32 product, and F32 restores it") {
    kt::CpuStateGuard guard;
    const Shape s{20, 70, 300, 0, 0, true};
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        std::mt19937 a(5), b(5);
        cpu::set_matmul_precision(cpu::MatmulPrecision::BF16);
        const std::vector<float> y16 = run_and_check(a, s, DType::F32, 1e-5, true);
        cpu::set_matmul_precision(cpu::MatmulPrecision::F32);
        const std::vector<float> y32 = run_and_check(b, s, DType::F32, 1e-5);
        // The same inputs with the f32 reference: bf16 rounding moves the results far more
        // than f32 summation does (about 2^-9 of each operand).
        double worst = 0, top = 0;
        for (size_t i = 0; i < y16.size(); ++i) {
            worst = std::max(worst, double(std::fabs(y16[i] - y32[i])));
            top = std::max(top, double(std::fabs(y32[i])));
        }
        CHECK_MESSAGE(worst > 1e-4 * top, std::string(cpu::isa_name(isa)) << ": bf16 and f32 differ by only " << worst / top);
    }
}

TEST_CASE("matmul with K = 0 writes the bias") {
    std::vector<float> y(6, 1.0f);
    const float bias[3] = {1, 2, 3};
    cpu::matmul(2, 3, 0, nullptr, 0, nullptr, DType::F32, bias, y.data(), 3);
    CHECK(y == std::vector<float>{1, 2, 3, 1, 2, 3});
    cpu::matmul(2, 3, 0, nullptr, 0, nullptr, DType::F32, nullptr, y.data(), 3);
    CHECK(y == std::vector<float>(6, 0.0f));
}

TEST_CASE("matmul rejects bad arguments with an error, never an abort") {
    std::vector<float> x(64, 1.0f), w(64, 1.0f), y(64, 0.0f);
    CHECK_THROWS_AS(cpu::matmul(-1, 2, 2, x.data(), 2, w.data(), DType::F32, nullptr, y.data(), 2), Error);
    CHECK_THROWS_AS(cpu::matmul(2, 2, 4, x.data(), 3, w.data(), DType::F32, nullptr, y.data(), 2), Error);
    CHECK_THROWS_AS(cpu::matmul(2, 4, 2, x.data(), 2, w.data(), DType::F32, nullptr, y.data(), 3), Error);
    CHECK_THROWS_AS(cpu::matmul(1, 1, 16, x.data(), 16, w.data(), DType::Q8_0, nullptr, y.data(), 1), Error);
    CHECK_THROWS_AS(cpu::matmul(1, 1, 4, x.data(), 4, w.data(), DType::I32, nullptr, y.data(), 1), Error);
    CHECK_THROWS_AS(cpu::matmul(2, 2, 2, x.data(), 2, w.data(), DType::F32, nullptr, x.data() + 1, 2), Error);
    CHECK_THROWS_AS(cpu::matmul(2, 2, 2, nullptr, 2, w.data(), DType::F32, nullptr, y.data(), 2), Error);
}

TEST_CASE("matmul epilogue: GELU, LayerScale multiply and residual add after the last k block") {
    kt::CpuStateGuard guard;
    std::mt19937 rng(99);
    // Few-rows path, odd tiles, several k blocks (with the tiny blocking), ldy padding.
    const Shape shapes[] = {{3, 37, 64, 0, 2, true}, {29, 65, 96, 1, 0, true}, {45, 70, 530, 0, 3, false}};
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        for (bool tiny : {false, true}) {
            const cpu::gemm::Kernel k = cpu::gemm::active_kernel(1 << 20, DType::F32, cpu::gemm::Product::Matmul);
            if (tiny) cpu::gemm::override_blocking(2 * k.mr, 32, 3 * k.nr, k.nr);
            for (const Shape& s : shapes)
                for (int nt : {1, 2}) {
                    cpu::set_threads(nt);
                    const int64_t ldy = s.N + s.ldy_extra;
                    const std::vector<float> x = kt::random_floats(rng, size_t(s.M * (s.K + s.ldx_extra)));
                    const kt::Weights w = kt::make_weights(rng, DType::F32, s.N, s.K);
                    const std::vector<float> bias = kt::random_floats(rng, size_t(s.N));
                    const std::vector<float> ls = kt::random_floats(rng, size_t(s.N));
                    const std::vector<float> res = kt::random_floats(rng, size_t(s.M * ldy));
                    std::vector<float> y(size_t(s.M * ldy), kSentinel);
                    cpu::Epilogue epi;
                    epi.origin = y.data();
                    epi.count = 3;
                    epi.steps[0].act = cpu::Activation::Gelu;
                    epi.steps[1] = {cpu::EpilogueStep::Mul, cpu::Activation::Relu, ls.data(), ldy};
                    epi.steps[2] = {cpu::EpilogueStep::Add, cpu::Activation::Relu, res.data(), 0};
                    cpu::matmul(s.M, s.N, s.K, x.data(), s.K + s.ldx_extra, w.bytes.data(), DType::F32,
                                s.bias ? bias.data() : nullptr, y.data(), ldy, &epi);
                    double worst = 0, top = 1;
                    for (int64_t m = 0; m < s.M; ++m)
                        for (int64_t n = 0; n < s.N; ++n) {
                            double acc = s.bias ? bias[size_t(n)] : 0.0;
                            for (int64_t kk = 0; kk < s.K; ++kk)
                                acc += double(x[size_t(m * (s.K + s.ldx_extra) + kk)]) * w.values[size_t(n * s.K + kk)];
                            const size_t o = size_t(m * ldy + n);
                            const double want = 0.5 * acc * (1 + std::erf(acc / std::sqrt(2.0))) * ls[size_t(n)] + res[o];
                            worst = std::max(worst, std::fabs(want - y[o]));
                            top = std::max(top, std::fabs(want));
                        }
                    CHECK_MESSAGE(worst / top < 1e-5, "M " << s.M << " N " << s.N << " K " << s.K << " isa "
                                                           << std::string(cpu::isa_name(isa)) << " tiny " << tiny << " threads " << nt
                                                           << ": error " << worst / top);
                }
            cpu::gemm::override_blocking(0, 0, 0, 0);
        }
    }
}
