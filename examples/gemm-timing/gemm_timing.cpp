// Timing of the CPU matmul and conv kernels (not a test, not built by CMake):
//   g++ -O2 -fopenmp -std=c++17 -Iddcore examples/gemm-timing/gemm_timing.cpp build-mm/libddcore.a -o build-mm/gemm_timing
//   build-mm/gemm_timing matmul M K N [isa threads reps [mc kc nc sweep]]
//   build-mm/gemm_timing conv batch cin cout h w k stride pad [isa threads reps]
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "tensor/cpu/gemm.h"
#include "tensor/cpu/kernels.h"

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

int main(int argc, char** argv) {
    if (argc < 2) return std::printf("see the comment at the top\n"), 1;
    const bool conv = std::strcmp(argv[1], "conv") == 0;
    auto arg = [&](int i, long def) { return argc > i ? std::atol(argv[i]) : def; };
    const int base = conv ? 10 : 5;
    cpu::set_isa(argc > base ? parse_isa(argv[base]) : cpu::best_isa());
    cpu::set_threads(int(arg(base + 1, 1)));
    const int reps = int(arg(base + 2, 3));
    if (!conv && argc > base + 3) cpu::gemm::override_blocking(arg(8, 0), arg(9, 0), arg(10, 0), arg(11, 0));

    if (!conv) {
        const int64_t M = arg(2, 2048), K = arg(3, 1536), N = arg(4, 4608);
        std::vector<float> x(size_t(M * K), 0.5f), w(size_t(N * K), 0.25f), b(size_t(N), 1.0f),
            y(size_t(M * N));
        const double s = best_seconds(reps, [&] {
            cpu::matmul(M, N, K, x.data(), K, w.data(), DType::F32, b.data(), y.data(), N);
        });
        std::printf("matmul M %lld K %lld N %lld %s %d threads: %.3f s, %.1f GFLOP/s wall, "
                    "%.1f GFLOP/s per busy core\n",
                    (long long)M, (long long)K, (long long)N, cpu::isa_name(cpu::active_isa()),
                    cpu::threads(), s, 2.0 * M * N * K / s * 1e-9, 2.0 * M * N * K / g_best_cpu * 1e-9);
    } else {
        cpu::Conv2dShape c{arg(2, 1), arg(3, 128), arg(5, 280), arg(6, 504), arg(4, 32),
                           arg(7, 3), arg(7, 3), arg(8, 1), arg(8, 1), arg(9, 1), arg(9, 1)};
        std::vector<float> in(size_t(c.batch * c.cin * c.h * c.w), 0.5f);
        std::vector<float> w(size_t(c.cout * c.cin * c.kh * c.kw), 0.25f), b(size_t(c.cout), 1.0f);
        std::vector<float> out(size_t(c.batch * c.cout * c.out_h() * c.out_w()));
        const double s = best_seconds(reps, [&] {
            cpu::conv2d(c, in.data(), w.data(), DType::F32, b.data(), out.data());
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
