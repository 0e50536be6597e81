// Run-time choice of the SIMD path and the OpenMP thread count.
#include <omp.h>
#if defined(__linux__)
#include <sched.h>
#endif
#if defined(DD_ARCH_X86)
#include <cpuid.h>
#endif

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <istream>
#include <set>
#include <string>
#include <utility>

#include "../error.h"
#include "kernels.h"

namespace dd::cpu {

static bool cpu_has(Isa isa) {
    switch (isa) {
    case Isa::Scalar: return true;
#if defined(DD_ARCH_X86)
    case Isa::Avx2: return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
                           __builtin_cpu_supports("f16c");
    case Isa::Avx512: return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                             __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq");
#endif
#if defined(DD_ARCH_ARM64)
    case Isa::Neon: return true;  // mandatory on AArch64
#endif
    default: return false;
    }
}

bool isa_supported(Isa isa) { return cpu_has(isa); }

// CPUID.(EAX=7, ECX=0):ECX bit 11 is AVX512_VNNI. It uses the zmm state, whose OS support
// cpu_has(Avx512) has checked (GCC's __builtin_cpu_supports tests XCR0 for AVX-512).
bool vnni_supported() {
#if defined(DD_ARCH_X86)
    unsigned eax = 0, ebx = 0, ecx = 0, edx = 0;
    if (!__get_cpuid_count(7, 0, &eax, &ebx, &ecx, &edx)) return false;
    return ((ecx >> 11) & 1u) != 0 && cpu_has(Isa::Avx512);
#else
    return false;
#endif
}

// CPUID.(EAX=7, ECX=1):EAX bit 5 is AVX512_BF16 (sub-leaf 1 exists if CPUID.(7, 0):EAX >= 1).
bool bf16_dot_supported() {
#if defined(DD_ARCH_X86)
    unsigned eax = 0, ebx = 0, ecx = 0, edx = 0;
    if (!__get_cpuid_count(7, 0, &eax, &ebx, &ecx, &edx) || eax < 1) return false;
    if (!__get_cpuid_count(7, 1, &eax, &ebx, &ecx, &edx)) return false;
    return ((eax >> 5) & 1u) != 0 && cpu_has(Isa::Avx512);
#else
    return false;
#endif
}

const char* isa_name(Isa isa) {
    switch (isa) {
    case Isa::Scalar: return "scalar";
    case Isa::Avx2: return "avx2";
    case Isa::Avx512: return "avx512";
    case Isa::Neon: return "neon";
    }
    return "?";
}

Isa best_isa() {
    Isa best = Isa::Scalar;
    for (Isa i : {Isa::Avx2, Isa::Avx512, Isa::Neon})
        if (cpu_has(i)) best = i;
    // DD_ISA caps the choice, e.g. to compare paths or to work around a broken CPU.
    if (const char* env = std::getenv("DD_ISA")) {
        for (Isa i : {Isa::Scalar, Isa::Avx2, Isa::Avx512, Isa::Neon})
            if (std::strcmp(env, isa_name(i)) == 0 && cpu_has(i) && int(i) <= int(best)) return i;
    }
    return best;
}

static Isa g_isa = best_isa();
static int g_threads = 0;
// DD_VNNI=0 keeps the AVX-512 int8 GEMM on its AVX-512BW kernel (to compare the two).
static bool g_vnni = [] {
    const char* env = std::getenv("DD_VNNI");
    return vnni_supported() && !(env && std::strcmp(env, "0") == 0);
}();

Isa active_isa() { return g_isa; }

bool vnni_enabled() { return g_vnni; }
bool vnni_active() { return g_vnni && g_isa == Isa::Avx512; }
void set_vnni(bool on) {
    if (on && !vnni_supported()) fail("AVX-512 VNNI is not available on this CPU or build");
    g_vnni = on;
}

// DD_BF16DOT=0 keeps bf16 precision on the f32 kernels (rounded operands), to compare the two.
static bool g_bf16_dot = [] {
    const char* env = std::getenv("DD_BF16DOT");
    return bf16_dot_supported() && !(env && std::strcmp(env, "0") == 0);
}();
bool bf16_dot_enabled() { return g_bf16_dot; }
bool bf16_dot_active() { return g_bf16_dot && g_isa == Isa::Avx512; }
void set_bf16_dot(bool on) {
    if (on && !bf16_dot_supported()) fail("AVX512_BF16 is not available on this CPU or build");
    g_bf16_dot = on;
}

static thread_local MatmulPrecision g_matmul_precision = MatmulPrecision::F32;
void set_matmul_precision(MatmulPrecision p) { g_matmul_precision = p; }
MatmulPrecision matmul_precision() { return g_matmul_precision; }

void set_isa(Isa isa) {
    if (!cpu_has(isa)) fail("SIMD path '%s' is not available on this CPU or build", isa_name(isa));
    g_isa = isa;
}

void set_threads(int n) {
    g_threads = n > 0 ? n : omp_get_num_procs();
    omp_set_num_threads(g_threads);
}

int threads() { return g_threads > 0 ? g_threads : omp_get_max_threads(); }

double nominal_mhz() {
    std::ifstream f("/proc/cpuinfo");
    for (std::string line; std::getline(f, line);)
        if (line.rfind("cpu MHz", 0) == 0) return std::atof(line.substr(line.find(':') + 1).c_str());
    return 0;
}

namespace {

// A chain of dependent integer adds of a register, 16 per iteration: one cycle each on every
// x86-64 and AArch64 core, while the loop's own counter runs beside it. A register operand, not
// an immediate: some cores fold chains of small immediate adds at rename, faster than one a
// cycle. Returns the sum so the chain cannot be dropped.
uint64_t add_chain(uint64_t iterations, uint64_t step) {
    uint64_t x = 0;
    for (uint64_t i = 0; i < iterations; ++i) {
#if defined(__x86_64__)
        asm volatile(
            "add %1, %0\n\tadd %1, %0\n\tadd %1, %0\n\tadd %1, %0\n\t"
            "add %1, %0\n\tadd %1, %0\n\tadd %1, %0\n\tadd %1, %0\n\t"
            "add %1, %0\n\tadd %1, %0\n\tadd %1, %0\n\tadd %1, %0\n\t"
            "add %1, %0\n\tadd %1, %0\n\tadd %1, %0\n\tadd %1, %0"
            : "+r"(x)
            : "r"(step));
#elif defined(__aarch64__)
        asm volatile(
            "add %0, %0, %1\n\tadd %0, %0, %1\n\tadd %0, %0, %1\n\tadd %0, %0, %1\n\t"
            "add %0, %0, %1\n\tadd %0, %0, %1\n\tadd %0, %0, %1\n\tadd %0, %0, %1\n\t"
            "add %0, %0, %1\n\tadd %0, %0, %1\n\tadd %0, %0, %1\n\tadd %0, %0, %1\n\t"
            "add %0, %0, %1\n\tadd %0, %0, %1\n\tadd %0, %0, %1\n\tadd %0, %0, %1"
            : "+r"(x)
            : "r"(step));
#else
        x += 16 * step;
#endif
    }
    return x;
}

} // namespace

double measured_mhz() {
#if defined(__x86_64__) || defined(__aarch64__)
    static const double mhz = [] {
        // Best of 8 runs of ~4 M cycles: a run the scheduler interrupts only comes out slower.
        constexpr uint64_t kIterations = 1 << 18, kAdds = 16 * kIterations;
        double best = 0;
        for (int run = 0; run < 8; ++run) {
            const auto t0 = std::chrono::steady_clock::now();
            const uint64_t sum = add_chain(kIterations, 1);
            const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            if (sum == kAdds && s > 0) best = std::max(best, double(kAdds) / s / 1e6);
        }
        return best;
    }();
    return mhz;
#else
    return 0;
#endif
}

double clock_mhz() {
    const double m = measured_mhz();
    return m > 0 ? m : nominal_mhz();
}

int count_physical_cores(std::istream& cpuinfo, const std::function<bool(long)>& usable) {
    std::set<std::pair<long, long>> cores;  // (physical id, core id)
    long processor = -1, package = -1, core = -1;
    int processors = 0;
    auto field = [](const std::string& line) { return std::atol(line.substr(line.find(':') + 1).c_str()); };
    auto close_block = [&] {
        if (processor >= 0 && (!usable || usable(processor))) {
            ++processors;
            if (core >= 0) cores.insert({package, core});
        }
        processor = package = core = -1;
    };
    for (std::string line; std::getline(cpuinfo, line);) {
        if (line.rfind("processor", 0) == 0) {
            close_block();
            processor = field(line);
        } else if (line.rfind("physical id", 0) == 0) {
            package = field(line);
        } else if (line.rfind("core id", 0) == 0) {
            core = field(line);
        }
    }
    close_block();
    return cores.empty() ? processors : int(cores.size());
}

int physical_cores() {
    static const int n = [] {
        std::function<bool(long)> usable;  // the CPUs this process may run on
#if defined(__linux__)
        cpu_set_t set;
        CPU_ZERO(&set);
        if (sched_getaffinity(0, sizeof set, &set) == 0)
            usable = [set](long p) { return p >= 0 && p < CPU_SETSIZE && CPU_ISSET(int(p), &set); };
#endif
        std::ifstream f("/proc/cpuinfo");
        const int c = f ? count_physical_cores(f, usable) : 0;
        return c > 0 ? c : omp_get_num_procs();
    }();
    return n;
}

int peak_cores(int threads) { return std::max(1, std::min(threads, physical_cores())); }

double peak_gflops_per_core(Isa isa) {
    const double lanes = isa == Isa::Avx512 ? 16 : isa == Isa::Avx2 ? 8 : isa == Isa::Neon ? 4 : 1;
    return 2.0 * lanes * 2.0 * clock_mhz() / 1000.0;
}

} // namespace dd::cpu
