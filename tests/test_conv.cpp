// cpu::conv2d and cpu::conv_transpose2d_kxk against direct double-precision loops, for every
// SIMD path this machine has, the weight types the shape allows, and one and two threads.
#include <doctest/doctest.h>

#include <cstdlib>
#include <random>
#include <vector>

#include "kernel_test_util.h"
#include "tensor/cpu/gemm.h"
#include "tensor/cpu/kernels.h"
#include "tensor/env_choice.h"
#include "tensor/error.h"

using namespace dd;

namespace {

// The quantized-weight cases hold the dequantize-then-f32 path to f32 accuracy (conv_transpose
// runs through cpu::matmul); the int8 GEMM has its own tests (test_matmul_int8.cpp).
const struct ForceDequantPath {
    ForceDequantPath() { dd::cpu::set_weight_path(dd::cpu::WeightPath::Dequant); }
} kForceDequantPath;


constexpr float kSentinel = -777.0f;
constexpr size_t kTail = 37;  // sentinel floats after the output, to catch stray writes

// fused: conv2d with the epilogue ReLU, + residual (output layout), * a vector over x.
void check_conv(std::mt19937& rng, const cpu::Conv2dShape& s, DType type, bool with_bias, bool fused = false) {
    const int64_t K = s.cin * s.kh * s.kw, oh = s.out_h(), ow = s.out_w();
    const std::vector<float> in = kt::random_floats(rng, size_t(s.batch * s.cin * s.h * s.w));
    const kt::Weights w = kt::make_weights(rng, type, s.cout, K);
    const std::vector<float> bias = kt::random_floats(rng, size_t(s.cout));
    const size_t n_out = size_t(s.batch * s.cout * oh * ow);
    std::vector<float> out(n_out + kTail, kSentinel);
    const std::vector<float> res = kt::random_floats(rng, n_out), row = kt::random_floats(rng, size_t(ow));
    cpu::Epilogue epi;
    epi.origin = out.data();
    epi.count = 3;
    epi.steps[1] = {cpu::EpilogueStep::Add, cpu::Activation::Relu, res.data(), 0};
    epi.steps[2] = {cpu::EpilogueStep::Mul, cpu::Activation::Relu, row.data(), ow};

    cpu::conv2d(s, in.data(), w.bytes.data(), type, with_bias ? bias.data() : nullptr, out.data(),
                fused ? &epi : nullptr);

    std::vector<double> want(n_out), scale(n_out);
    for (int64_t n = 0; n < s.batch; ++n)
        for (int64_t co = 0; co < s.cout; ++co)
            for (int64_t y = 0; y < oh; ++y)
                for (int64_t x = 0; x < ow; ++x) {
                    double acc = with_bias ? bias[size_t(co)] : 0.0, mag = std::fabs(acc);
                    for (int64_t ci = 0; ci < s.cin; ++ci)
                        for (int64_t ky = 0; ky < s.kh; ++ky)
                            for (int64_t kx = 0; kx < s.kw; ++kx) {
                                const int64_t iy = y * s.stride_h + ky - s.pad_h;
                                const int64_t ix = x * s.stride_w + kx - s.pad_w;
                                if (iy < 0 || iy >= s.h || ix < 0 || ix >= s.w) continue;
                                const double p = double(in[size_t(((n * s.cin + ci) * s.h + iy) * s.w + ix)]) *
                                                 w.values[size_t(co * K + (ci * s.kh + ky) * s.kw + kx)];
                                acc += p;
                                mag += std::fabs(p);
                            }
                    const size_t o = size_t(((n * s.cout + co) * oh + y) * ow + x);
                    want[o] = fused ? (std::max(acc, 0.0) + res[o]) * row[size_t(x)] : acc;
                    scale[o] = fused ? (mag + std::fabs(res[o])) * std::fabs(row[size_t(x)]) + 1e-6 : mag;
                }
    for (size_t i = n_out; i < out.size(); ++i) REQUIRE_MESSAGE(out[i] == kSentinel, "wrote past the output");
    out.resize(n_out);
    const double err = kt::worst_relative_error(out, want, scale);
    CHECK_MESSAGE(err <= 1e-5, "conv " << s.kh << "x" << s.kw << " stride " << s.stride_h << "x"
                                       << s.stride_w << " pad " << s.pad_h << "x" << s.pad_w << " "
                                       << s.cin << "->" << s.cout << " at " << s.h << "x" << s.w
                                       << " batch " << s.batch << " type " << std::string(dtype_name(type))
                                       << " isa " << std::string(cpu::isa_name(cpu::active_isa())) << " threads "
                                       << cpu::threads() << std::string(fused ? " fused" : "") << ": relative error " << err);
}

cpu::Conv2dShape conv(int64_t batch, int64_t cin, int64_t h, int64_t w, int64_t cout, int64_t kh,
                      int64_t kw, int64_t sh, int64_t sw, int64_t ph, int64_t pw) {
    return cpu::Conv2dShape{batch, cin, h, w, cout, kh, kw, sh, sw, ph, pw};
}

} // namespace

TEST_CASE("conv2d matches a direct double-precision convolution") {
    kt::CpuStateGuard guard;
    std::mt19937 rng(4321);
    const std::vector<cpu::Conv2dShape> shapes = {
        conv(1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0),      // everything 1
        conv(2, 3, 7, 9, 5, 3, 3, 1, 1, 1, 1),      // 3x3 s1 p1, batch 2
        conv(1, 32, 9, 11, 17, 3, 3, 1, 1, 1, 1),   // K = 288: every block type
        conv(2, 5, 11, 13, 9, 3, 3, 2, 2, 1, 1),    // 3x3 s2 p1
        conv(1, 32, 10, 14, 33, 3, 3, 2, 2, 1, 1),  // 3x3 s2 p1, block types
        conv(3, 7, 5, 6, 4, 1, 1, 1, 1, 0, 0),      // 1x1
        conv(1, 64, 13, 7, 40, 1, 1, 1, 1, 0, 0),   // 1x1, block types
        conv(2, 3, 28, 42, 7, 14, 14, 14, 14, 0, 0),  // patch embed
        conv(1, 8, 14, 28, 16, 2, 2, 2, 2, 0, 0),   // 2x2 s2, K = 32
        conv(1, 8, 5, 7, 3, 2, 2, 1, 1, 0, 0),      // 2x2 s1 p0
        conv(2, 4, 9, 8, 6, 5, 3, 2, 1, 1, 2),      // uneven kernel, stride and padding
        conv(1, 3, 4, 5, 2, 3, 3, 1, 1, 2, 2),      // padding larger than needed
        conv(1, 2, 3, 3, 3, 3, 3, 3, 3, 0, 0),      // one output pixel
        conv(1, 40, 23, 37, 33, 3, 3, 1, 1, 1, 1),  // K = 360 spans k blocks; odd channel count
        conv(1, 256, 5, 7, 9, 1, 1, 1, 1, 0, 0),    // K = 256: k-quants too
        conv(2, 64, 6, 8, 5, 2, 2, 2, 2, 0, 0),     // K = 256 through im2col
        conv(1, 64, 7, 130, 6, 2, 2, 1, 1, 0, 0),   // K = 256, wide enough to read in place
        conv(2, 32, 5, 7, 130, 1, 1, 1, 1, 0, 0),   // 1x1 with B packed: strips cross images
        conv(1, 64, 9, 40, 128, 1, 1, 1, 1, 0, 0),  // 1x1 packed: whole strips and a tail
        // Winograd: odd output sizes (half tiles), no padding and extra padding, channels over
        // the k block, several channel groups, enough tiles for several blocks per thread.
        conv(2, 32, 7, 10, 70, 3, 3, 1, 1, 1, 1),
        conv(1, 32, 9, 8, 65, 3, 3, 1, 1, 0, 0),
        conv(1, 32, 5, 6, 13, 3, 3, 1, 1, 2, 2),
        conv(1, 288, 6, 5, 20, 3, 3, 1, 1, 1, 1),
        conv(1, 8, 64, 70, 64, 3, 3, 1, 1, 1, 1),
    };
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        for (cpu::ConvPath path : {cpu::ConvPath::Gemm, cpu::ConvPath::Winograd}) {
            cpu::set_conv_path(path);
            for (const auto& s : shapes) {
                if (path == cpu::ConvPath::Winograd && !(s.kh == 3 && s.kw == 3 && s.stride_h == 1 && s.stride_w == 1))
                    continue;  // the GEMM paths again
                for (DType type : kt::all_weight_types()) {
                    if ((s.cin * s.kh * s.kw) % kt::block_of(type) != 0) continue;
                    for (int nt : {1, 2}) {
                        cpu::set_threads(nt);
                        std::mt19937 same = rng;
                        check_conv(same, s, type, nt == 1 || type != DType::F16);
                    }
                    rng.discard(1);
                }
            }
        }
    }
}

TEST_CASE("conv2d on wide images: in-place interior, copied borders, several windows") {
    kt::CpuStateGuard guard;
    cpu::set_conv_path(cpu::ConvPath::Gemm);
    std::mt19937 rng(77);
    // 64 channels x 202 padded columns: a band holds far fewer than the 100 output rows.
    const cpu::Conv2dShape big = conv(2, 64, 100, 200, 5, 3, 3, 1, 1, 1, 1);
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        for (int nt : {1, 2}) {
            cpu::set_threads(nt);
            check_conv(rng, big, DType::F32, true);
            check_conv(rng, conv(1, 64, 100, 200, 3, 1, 1, 1, 1, 0, 0), DType::Q8_0, true);
            // Wide enough to be read in place, with odd sizes and an uneven kernel.
            check_conv(rng, conv(2, 3, 9, 150, 5, 3, 3, 1, 1, 1, 1), DType::F32, true);
            check_conv(rng, conv(1, 2, 7, 131, 3, 5, 3, 1, 1, 2, 1), DType::F32, false);
            check_conv(rng, conv(3, 4, 3, 129, 2, 3, 2, 1, 1, 0, 1), DType::F16, true);
        }
    }
}

namespace {

// Runs fn on every ISA path, by the GEMM paths and by Winograd (3x3 stride 1 only; the others
// run the GEMM paths either way), with the default blocking and with tiny cache blocks
// (several row blocks, k blocks of 32, panels of three strips, sweeps of one strip), on 1 and
// 2 threads.
template <class F>
void for_every_path_blocking_and_threads(F fn) {
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        for (cpu::ConvPath path : {cpu::ConvPath::Gemm, cpu::ConvPath::Winograd}) {
            cpu::set_conv_path(path);
            for (bool tiny : {false, true}) {
                const cpu::gemm::Kernel k = cpu::gemm::active_kernel(1 << 20, DType::F32, cpu::gemm::Product::Conv);
                if (tiny) cpu::gemm::override_blocking(2 * k.mr, 32, 3 * k.nr, k.nr);
                for (int nt : {1, 2}) {
                    cpu::set_threads(nt);
                    fn();
                }
                cpu::gemm::override_blocking(0, 0, 0, 0);
            }
        }
    }
}

} // namespace

TEST_CASE("conv2d with tiny cache blocks and many output channels") {
    kt::CpuStateGuard guard;
    std::mt19937 rng(31);
    for_every_path_blocking_and_threads([&] {
        check_conv(rng, conv(2, 32, 6, 7, 200, 3, 3, 1, 1, 1, 1), DType::Q8_0, true);
        check_conv(rng, conv(1, 16, 9, 10, 190, 2, 2, 2, 2, 0, 0), DType::Q4_1, true);
        check_conv(rng, conv(2, 40, 5, 9, 37, 1, 1, 1, 1, 0, 0), DType::F32, false);
    });
}

TEST_CASE("conv2d epilogue (ReLU, residual add, row-vector multiply) on every path") {
    kt::CpuStateGuard guard;
    std::mt19937 rng(2024);
    const std::vector<cpu::Conv2dShape> shapes = {
        conv(2, 64, 30, 200, 5, 3, 3, 1, 1, 1, 1),  // in place + copied borders (gathered tiles)
        conv(1, 40, 23, 37, 33, 3, 3, 1, 1, 1, 1),  // narrow: copied whole, K spans k blocks
        conv(2, 5, 11, 13, 9, 3, 3, 2, 2, 1, 1),    // im2col
        conv(3, 7, 5, 6, 4, 1, 1, 1, 1, 0, 0),      // 1x1, output rows run on across images
        conv(2, 16, 9, 40, 130, 1, 1, 1, 1, 0, 0),  // 1x1 with B packed
    };
    for_every_path_blocking_and_threads([&] {
        for (const auto& s : shapes) check_conv(rng, s, DType::F32, true, true);
    });
}

TEST_CASE("conv2d rejects bad shapes with an error") {
    std::vector<float> buf(1024, 0.0f);
    CHECK_THROWS_AS(cpu::conv2d(conv(1, 1, 2, 2, 1, 3, 3, 1, 1, 0, 0), buf.data(), buf.data(),
                                DType::F32, nullptr, buf.data() + 512), Error);
    CHECK_THROWS_AS(cpu::conv2d(conv(1, 1, 4, 4, 1, 3, 3, 0, 1, 0, 0), buf.data(), buf.data(),
                                DType::F32, nullptr, buf.data() + 512), Error);
    CHECK_THROWS_AS(cpu::conv2d(conv(1, 3, 4, 4, 1, 3, 3, 1, 1, 1, 1), buf.data(), buf.data(),
                                DType::Q4_0, nullptr, buf.data() + 512), Error);
    CHECK_THROWS_AS(cpu::conv_transpose2d_kxk(1, 3, 2, 2, 1, 0, buf.data(), buf.data(), DType::F32,
                                              nullptr, buf.data() + 512), Error);
}

TEST_CASE("conv_transpose2d_kxk matches the block scatter definition") {
    kt::CpuStateGuard guard;
    std::mt19937 rng(555);
    struct Case { int64_t batch, cin, h, w, cout, k; };
    const std::vector<Case> cases = {{1, 1, 1, 1, 1, 2}, {2, 5, 3, 4, 3, 2}, {1, 32, 5, 7, 6, 4},
                                     {3, 64, 4, 9, 5, 2}, {1, 7, 6, 5, 33, 4}, {2, 3, 2, 3, 2, 1}};
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        for (const Case& c : cases)
            for (DType type : kt::all_weight_types()) {
                if (c.cin % kt::block_of(type) != 0) continue;
                for (int nt : {1, 2}) {
                    cpu::set_threads(nt);
                    const int64_t oh = c.h * c.k, ow = c.w * c.k;
                    const std::vector<float> in = kt::random_floats(rng, size_t(c.batch * c.cin * c.h * c.w));
                    const kt::Weights w = kt::make_weights(rng, type, c.cout * c.k * c.k, c.cin);
                    const std::vector<float> bias = kt::random_floats(rng, size_t(c.cout));
                    const bool with_bias = nt == 1 || c.k == 4;
                    const size_t n_out = size_t(c.batch * c.cout * oh * ow);
                    std::vector<float> out(n_out + kTail, kSentinel);
                    cpu::conv_transpose2d_kxk(c.batch, c.cin, c.h, c.w, c.cout, c.k, in.data(),
                                              w.bytes.data(), type, with_bias ? bias.data() : nullptr,
                                              out.data());
                    std::vector<double> want(n_out), scale(n_out);
                    for (int64_t n = 0; n < c.batch; ++n)
                        for (int64_t co = 0; co < c.cout; ++co)
                            for (int64_t y = 0; y < c.h; ++y)
                                for (int64_t x = 0; x < c.w; ++x)
                                    for (int64_t a = 0; a < c.k; ++a)
                                        for (int64_t b = 0; b < c.k; ++b) {
                                            double acc = with_bias ? bias[size_t(co)] : 0.0, mag = std::fabs(acc);
                                            for (int64_t ci = 0; ci < c.cin; ++ci) {
                                                const double p =
                                                    double(in[size_t(((n * c.cin + ci) * c.h + y) * c.w + x)]) *
                                                    w.values[size_t(((co * c.k + a) * c.k + b) * c.cin + ci)];
                                                acc += p;
                                                mag += std::fabs(p);
                                            }
                                            const size_t o = size_t(((n * c.cout + co) * oh + c.k * y + a) * ow + c.k * x + b);
                                            want[o] = acc;
                                            scale[o] = mag;
                                        }
                    for (size_t i = n_out; i < out.size(); ++i) REQUIRE(out[i] == kSentinel);
                    out.resize(n_out);
                    const double err = kt::worst_relative_error(out, want, scale);
                    CHECK_MESSAGE(err <= 1e-5, "conv_transpose k " << c.k << " " << c.cin << "->" << c.cout
                                                                   << " type " << std::string(dtype_name(type)) << " isa "
                                                                   << std::string(cpu::isa_name(isa)) << " threads " << nt
                                                                   << ": relative error " << err);
                }
            }
    }
}

TEST_CASE("env_choice: DD_CONV's values select the conv path, anything else is Auto") {
    const auto read = [](const char* value) {
        if (value) setenv("DD_TEST_CHOICE", value, 1);
        else unsetenv("DD_TEST_CHOICE");
        return env_choice<cpu::ConvPath>("DD_TEST_CHOICE", {"gemm", "winograd"});
    };
    CHECK(read("gemm") == cpu::ConvPath::Gemm);
    CHECK(read("winograd") == cpu::ConvPath::Winograd);
    CHECK(read(nullptr) == cpu::ConvPath::Auto);
    CHECK(read("") == cpu::ConvPath::Auto);
    CHECK(read("Winograd") == cpu::ConvPath::Auto);  // names are exact, as documented
    CHECK(read("gemmx") == cpu::ConvPath::Auto);
    unsetenv("DD_TEST_CHOICE");
}
