// Timing of the CPU matmul and conv kernels (not a test, not built by CMake):
//   g++ -O2 -fopenmp -std=c++17 -Iddcore examples/gemm-timing/gemm_timing.cpp build-mm/libddcore.a -o build-mm/gemm_timing
//   build-mm/gemm_timing matmul M K N [isa threads reps [mc kc nc sweep]]
//   build-mm/gemm_timing conv batch cin cout h w k stride pad [isa threads reps]
//   build-mm/gemm_timing convt batch cin cout h w k [isa threads reps]
// DD_TIMING_WTYPE=q4_0 (etc.) times weights of that type instead of f32.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "tensor/cpu/gemm.h"
#include "tensor/cpu/kernels.h"
#include "tensor/dtype.h"
#include "tensor/quant.h"

using namespace dd;

static double now() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

static cpu::Isa parse_isa(const char* s) {
    for (auto i : {cpu::Isa::Scalar, cpu::Isa::Avx2, cpu::Isa::Avx512, cpu::Isa::Neon})
        if (std::strcmp(s, cpu::isa_name(i)) == 0) return i;
    return cpu::best_isa();
}

static double cpu_now() {
    timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

// Best wall time, and best CPU time over all threads: on a machine shared with other jobs the
// second still tells how fast the code runs while it has a core.
static double g_best_cpu = 0;
template <class F>
static double best_seconds(int reps, F&& f) {
    f();  // warm-up: page faults, caches
    double best = 1e30, best_cpu = 1e30;
    for (int r = 0; r < reps; ++r) {
        const double t0 = now(), c0 = cpu_now();
        f();
        best = std::min(best, now() - t0);
        best_cpu = std::min(best_cpu, cpu_now() - c0);
    }
    g_best_cpu = best_cpu;
    return best;
}

// Weights of `rows` x `cols` in the type named by DD_TIMING_WTYPE (default f32).
static DType g_wtype = DType::F32;
static std::vector<unsigned char> weights(int64_t rows, int64_t cols) {
    std::vector<float> f(size_t(rows * cols));
    for (size_t i = 0; i < f.size(); ++i) f[i] = float(int(i % 17) - 8) / 16.0f;
    const size_t rb = dtype_row_bytes(g_wtype, cols);
    std::vector<unsigned char> w(rb * size_t(rows));
    for (int64_t r = 0; r < rows; ++r) quantize_row(g_wtype, &f[size_t(r * cols)], &w[size_t(r) * rb], cols);
    return w;
}

int main(int argc, char** argv) {
    if (argc < 2) return std::printf("see the comment at the top\n"), 1;
    if (const char* t = std::getenv("DD_TIMING_WTYPE")) dtype_from_name(t, &g_wtype);
    const bool conv = std::strcmp(argv[1], "conv") == 0, convt = std::strcmp(argv[1], "convt") == 0;
    auto arg = [&](int i, long def) { return argc > i ? std::atol(argv[i]) : def; };
    const int base = conv ? 10 : convt ? 8 : 5;
    cpu::set_isa(argc > base ? parse_isa(argv[base]) : cpu::best_isa());
    cpu::set_threads(int(arg(base + 1, 1)));
    const int reps = int(arg(base + 2, 3));
    if (!conv && argc > base + 3) cpu::gemm::override_blocking(arg(8, 0), arg(9, 0), arg(10, 0), arg(11, 0));

    if (convt) {
        const int64_t n = arg(2, 24), cin = arg(3, 256), cout = arg(4, 256), h = arg(5, 20),
                      w = arg(6, 36), k = arg(7, 4);
        std::vector<float> in(size_t(n * cin * h * w), 0.5f), b(size_t(cout), 1.0f);
        std::vector<float> out(size_t(n * cout * h * k * w * k));
        const std::vector<unsigned char> wt = weights(cout * k * k, cin);
        const double s = best_seconds(reps, [&] {
            cpu::conv_transpose2d_kxk(n, cin, h, w, cout, k, in.data(), wt.data(), g_wtype, b.data(), out.data());
        });
        const double flop = 2.0 * n * h * w * cin * cout * k * k;
        std::printf("convt k%lld %lld->%lld at %lldx%lld x%lld %s %s %d threads: %.3f s, %.1f GFLOP/s wall, "
                    "%.1f GFLOP/s per busy core\n",
                    (long long)k, (long long)cin, (long long)cout, (long long)h, (long long)w,
                    (long long)n, dtype_name(g_wtype), cpu::isa_name(cpu::active_isa()), cpu::threads(),
                    s, flop / s * 1e-9, flop / g_best_cpu * 1e-9);
    } else if (!conv) {
        const int64_t M = arg(2, 2048), K = arg(3, 1536), N = arg(4, 4608);
        std::vector<float> x(size_t(M * K), 0.5f), b(size_t(N), 1.0f), y(size_t(M * N));
        const std::vector<unsigned char> w = weights(N, K);
        const double s = best_seconds(reps, [&] {
            cpu::matmul(M, N, K, x.data(), K, w.data(), g_wtype, b.data(), y.data(), N);
        });
        std::printf("matmul M %lld K %lld N %lld %s %s %d threads: %.3f s, %.1f GFLOP/s wall, "
                    "%.1f GFLOP/s per busy core\n",
                    (long long)M, (long long)K, (long long)N, dtype_name(g_wtype), cpu::isa_name(cpu::active_isa()),
                    cpu::threads(), s, 2.0 * M * N * K / s * 1e-9, 2.0 * M * N * K / g_best_cpu * 1e-9);
    } else {
        cpu::Conv2dShape c{arg(2, 1), arg(3, 128), arg(5, 280), arg(6, 504), arg(4, 32),
                           arg(7, 3), arg(7, 3), arg(8, 1), arg(8, 1), arg(9, 1), arg(9, 1)};
        std::vector<float> in(size_t(c.batch * c.cin * c.h * c.w), 0.5f);
        const std::vector<unsigned char> w = weights(c.cout, c.cin * c.kh * c.kw);
        std::vector<float> b(size_t(c.cout), 1.0f);
        std::vector<float> out(size_t(c.batch * c.cout * c.out_h() * c.out_w()));
        const double s = best_seconds(reps, [&] {
            cpu::conv2d(c, in.data(), w.data(), g_wtype, b.data(), out.data());
        });
        const double flop = 2.0 * c.batch * c.cout * c.out_h() * c.out_w() * c.cin * c.kh * c.kw;
        std::printf("conv %lldx%lld s%lld p%lld %lld->%lld at %lldx%lld x%lld %s %d threads: %.3f s, "
                    "%.1f GFLOP/s wall, %.1f GFLOP/s per busy core\n",
                    (long long)c.kh, (long long)c.kw, (long long)c.stride_h, (long long)c.pad_h,
                    (long long)c.cin, (long long)c.cout, (long long)c.h, (long long)c.w,
                    (long long)c.batch, cpu::isa_name(cpu::active_isa()), cpu::threads(), s,
                    flop / s * 1e-9, flop / g_best_cpu * 1e-9);
    }
    return 0;
}
