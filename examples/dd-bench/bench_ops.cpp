#include "bench_ops.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <functional>
#include <random>
#include <sstream>
#include <thread>

#include "cli_args.h"
#include "tensor/cpu/kernels.h"
#include "tensor/error.h"
#include "tensor/quant.h"

using namespace dd;

namespace {

// A comma-separated list; an empty entry ("1,,2", "1,") is an error naming the flag.
std::vector<std::string> split(const dd::cli::Args& cli, const std::string& flag, const std::string& s) {
    std::vector<std::string> out;
    std::stringstream ss(s);
    for (std::string item; std::getline(ss, item, ',');) out.push_back(item);
    if (s.empty() || s.back() == ',' || std::find(out.begin(), out.end(), "") != out.end())
        cli.fail(flag + " takes a comma-separated list without empty entries, got '" + s + "'");
    return out;
}

std::vector<float> randn(size_t n, uint32_t seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<float> d(0.0f, 1.0f);
    std::vector<float> v(n);
    for (float& x : v) x = d(rng);
    return v;
}

// Wall-clock seconds, or with --cpu-time the process's CPU seconds: on a machine shared with
// other work a one-thread run is then not charged for the time it waits for a core (with
// several threads it is charged for their spinning).
bool g_cpu_time = false;
double now_seconds() {
    if (!g_cpu_time) return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
    timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

// Best of `reps` runs after one warm-up, in seconds.
double best_time(int reps, const std::function<void()>& fn) {
    fn();
    double best = 1e30;
    for (int r = 0; r < reps; ++r) {
        const double t0 = now_seconds();
        fn();
        best = std::min(best, now_seconds() - t0);
    }
    return best;
}

struct Row { std::string kernel, shape, type, path; int threads; double seconds, gflop; };

} // namespace

int bench_ops(const std::vector<std::string>& args) {
    std::vector<int> thread_counts = {1, int(std::thread::hardware_concurrency())};
    std::vector<std::string> types = {"f32", "f16", "bf16", "q8_0", "q4_0", "q4_1", "q5_0",
                                      "q5_1", "q4_k", "q5_k", "q6_k"};
    // Quantized weights: the int8 GEMM and dequantize-to-f32, side by side (what the Auto rule
    // in tensor/cpu/qgemm.cpp is based on); "auto" runs whichever the rule picks.
    std::vector<std::string> paths = {"int8", "dequant"};
    std::vector<std::string> kernels = {"matmul", "conv", "attention"};
    bool full = false;
    int64_t tokens = 0;  // --tokens: M of the matmuls (0: by --full)
    int reps = 3;
    dd::cli::Args cli("dd-bench ops", args);
    while (cli.next()) {
        const std::string& a = cli.arg();
        if (a == "--threads") {
            thread_counts.clear();
            for (const std::string& t : split(cli, "--threads", cli.value())) {
                long long n = 0;
                if (!dd::cli::parse_int(t, &n) || n < 1 || n > 4096)
                    cli.fail("--threads takes counts in [1, 4096] separated by commas, got '" + t + "'");
                thread_counts.push_back(int(n));
            }
        } else if (a == "--types") {
            types = split(cli, "--types", cli.value());
            for (const std::string& tname : types) {
                DType t;
                if (!dtype_from_name(tname, &t)) cli.fail("unknown --types entry '" + tname + "'");
            }
        } else if (a == "--isa") {
            const std::string name = cli.value();
            bool ok = false;
            for (cpu::Isa isa : {cpu::Isa::Scalar, cpu::Isa::Avx2, cpu::Isa::Avx512, cpu::Isa::Neon})
                if (name == cpu::isa_name(isa)) { cpu::set_isa(isa); ok = true; }
            if (!ok) cli.fail("unknown --isa '" + name + "' (scalar, avx2, avx512, neon)");
        } else if (a == "--paths") {
            paths = split(cli, "--paths", cli.value());
            for (const std::string& p : paths)
                if (p != "int8" && p != "dequant" && p != "auto")
                    cli.fail("unknown --paths entry '" + p + "' (int8, dequant, auto)");
        } else if (a == "--kernels") {
            kernels = split(cli, "--kernels", cli.value());
            for (const std::string& k : kernels)
                if (k != "matmul" && k != "conv" && k != "attention")
                    cli.fail("unknown --kernels entry '" + k + "' (matmul, conv, attention)");
        } else if (a == "--cpu-time") {
            g_cpu_time = true;
        } else if (a == "--full") {
            full = true;
        } else if (a == "--tokens") {
            tokens = cli.integer(1, 1 << 24);
        } else if (a == "--reps") {
            reps = int(cli.integer(1, 1000));
        } else {
            cli.fail("unknown option '" + a + "'");
        }
    }
    const cpu::Isa isa = cpu::active_isa();
    std::printf("dd-bench ops: isa %s, %.0f MHz nominal, %.0f MHz measured, est. f32 peak %.1f GFLOP/s per core, "
                "%d physical cores%s%s\n",
                cpu::isa_name(isa), cpu::nominal_mhz(), cpu::measured_mhz(), cpu::peak_gflops_per_core(isa),
                cpu::physical_cores(),
                full ? "" : " (reduced shapes; --full for the real ones)", g_cpu_time ? ", timed by process CPU time" : "");
    // The int8 rows run this micro-kernel (avx512-vnni where the CPU has VNNI; DD_VNNI=0 or
    // --isa avx2 select the others).
    std::printf("int8 kernel: %s%s\n", cpu::int8_kernel_name(),
                cpu::vnni_supported() && !cpu::vnni_enabled() ? " (VNNI turned off: DD_VNNI=0)" : "");
    std::vector<Row> rows;
    auto wanted = [&](const char* k) { return std::find(kernels.begin(), kernels.end(), k) != kernels.end(); };

    // The ViT-G linear shapes: qkv (K 1536 -> N 4608) and SwiGLU w3 (K 4096 -> N 1536), over
    // M tokens: 17 304 for a 4 x 6 clip, 4 326 for one frame of 6 views, 721 for one view.
    const int64_t M = tokens > 0 ? tokens : full ? 17304 : 2048;
    const int64_t shapes[][2] = {{1536, 4608}, {4096, 1536}};
    const auto x = randn(size_t(M) * 4096, 1);
    std::vector<float> y(size_t(M) * 4608);
    for (const auto& kn : shapes) {
        if (!wanted("matmul")) break;
        const int64_t K = kn[0], N = kn[1];
        const auto wf = randn(size_t(N * K), 2);
        for (const std::string& tname : types) {
            DType t;
            dtype_from_name(tname, &t);  // checked with the arguments
            const bool quant = dtype_traits(t).quantized;
            std::vector<unsigned char> w(dtype_row_bytes(t, K) * size_t(N));
            for (int64_t r = 0; r < N; ++r) quantize_row(t, &wf[size_t(r * K)], &w[size_t(r) * dtype_row_bytes(t, K)], K);
            for (const std::string& path : quant ? paths : std::vector<std::string>{"f32"}) {
                cpu::set_weight_path(path == "int8" ? cpu::WeightPath::Int8
                                     : path == "dequant" ? cpu::WeightPath::Dequant : cpu::WeightPath::Auto);
                const std::string shown = path == "auto" ? (cpu::int8_matmul_used(t, M) ? "auto: int8" : "auto: dequant") : path;
                for (int th : thread_counts) {
                    cpu::set_threads(th);
                    double s = best_time(reps, [&] { cpu::matmul(M, N, K, x.data(), K, w.data(), t, nullptr, y.data(), N); });
                    rows.push_back({"matmul", strfmt("%lldx%lldx%lld", (long long)M, (long long)K, (long long)N), tname,
                                    shown, th, s, 2.0 * M * N * K * 1e-9});
                }
            }
            cpu::set_weight_path(cpu::WeightPath::Auto);
        }
    }
    // Convolutions at the model's shapes, one image (the model runs 24 per clip, ops.md §2).
    struct ConvCase { const char* name; cpu::Conv2dShape s; };
    const ConvCase convs[] = {
        {"3x3 8->64 280x504 (depth encoder)", {1, 8, 280, 504, 64, 3, 3, 1, 1, 1, 1}},
        {"3x3 64->128 280x504 (depth encoder)", {1, 64, 280, 504, 128, 3, 3, 1, 1, 1, 1}},
        {"3x3 128->256 280x504 (depth encoder)", {1, 128, 280, 504, 256, 3, 3, 1, 1, 1, 1}},
        {"14x14/14 256->1536 280x504 (depth patch embed)", {1, 256, 280, 504, 1536, 14, 14, 14, 14, 0, 0}},
        {"14x14/14 3->1536 280x504 (patch embed)", {1, 3, 280, 504, 1536, 14, 14, 14, 14, 0, 0}},
        {"3x3 256->256 80x144 (RCU)", {1, 256, 80, 144, 256, 3, 3, 1, 1, 1, 1}},
        {"3x3 256->256 40x72 (RCU)", {1, 256, 40, 72, 256, 3, 3, 1, 1, 1, 1}},
        {"3x3 1024->256 20x36 (layer3_rn)", {1, 1024, 20, 36, 256, 3, 3, 1, 1, 1, 1}},
        {"3x3/2 1024->1024 20x36 (resize_layers.3)", {1, 1024, 20, 36, 1024, 3, 3, 2, 2, 1, 1}},
        {"3x3 256->128 160x288 (output_conv1)", {1, 256, 160, 288, 128, 3, 3, 1, 1, 1, 1}},
        {"3x3 128->32 280x504 (output_conv2)", {1, 128, 280, 504, 32, 3, 3, 1, 1, 1, 1}},
        {"3x3 32->32 280x504 (scale_output_conv2)", {1, 32, 280, 504, 32, 3, 3, 1, 1, 1, 1}},
        {"1x1 256->256 160x288 (out_conv)", {1, 256, 160, 288, 256, 1, 1, 1, 1, 0, 0}},
        {"1x1 128->32 280x504 (scale_output_conv2)", {1, 128, 280, 504, 32, 1, 1, 1, 1, 0, 0}},
    };
    for (const ConvCase& c : convs) {
        if (!wanted("conv")) break;
        const auto in = randn(size_t(c.s.batch * c.s.cin * c.s.h * c.s.w), 3);
        const auto wt = randn(size_t(c.s.cout * c.s.cin * c.s.kh * c.s.kw), 4);
        const auto bias = randn(size_t(c.s.cout), 5);
        std::vector<float> out(size_t(c.s.batch * c.s.cout * c.s.out_h() * c.s.out_w()));
        const double gflop = 2.0 * double(out.size()) * double(c.s.cin * c.s.kh * c.s.kw) * 1e-9;
        for (int th : thread_counts) {
            cpu::set_threads(th);
            double s = best_time(reps, [&] { cpu::conv2d(c.s, in.data(), wt.data(), DType::F32, bias.data(), out.data()); });
            rows.push_back({"conv2d", c.name, "f32", "f32", th, s, gflop});
        }
    }
    // Transposed convolutions of the DPT resize layers (kernel = stride), one image.
    struct ConvTCase { const char* name; int64_t cin, h, w, cout, k; };
    const ConvTCase convts[] = {
        {"k4s4 256->256 20x36 (resize_layers.0)", 256, 20, 36, 256, 4},
        {"k2s2 512->512 20x36 (resize_layers.1)", 512, 20, 36, 512, 2},
    };
    for (const ConvTCase& c : convts) {
        if (!wanted("conv")) break;
        const auto in = randn(size_t(c.cin * c.h * c.w), 6);
        const auto wt = randn(size_t(c.cout * c.k * c.k * c.cin), 7);
        const auto bias = randn(size_t(c.cout), 8);
        std::vector<float> out(size_t(c.cout * c.h * c.k * c.w * c.k));
        const double gflop = 2.0 * double(out.size()) * double(c.cin) * 1e-9;
        for (int th : thread_counts) {
            cpu::set_threads(th);
            double s = best_time(reps, [&] {
                cpu::conv_transpose2d_kxk(1, c.cin, c.h, c.w, c.cout, c.k, in.data(), wt.data(), DType::F32,
                                          bias.data(), out.data());
            });
            rows.push_back({"conv_transpose2d", c.name, "f32", "f32", th, s, gflop});
        }
    }
    // Attention: global (all 24 images) and local (one image) sequences, head dim 64.
    struct AttnCase { const char* name; int64_t batch, heads, L; };
    const AttnCase attns[] = {
        {"global", 1, full ? 24 : 1, full ? 17304 : 4096},
        {"local", full ? 24 : 4, full ? 24 : 4, 721},
    };
    for (const AttnCase& c : attns) {
        if (!wanted("attention")) break;
        const int64_t D = 64, row = 3 * c.heads * D;
        const auto qkv = randn(size_t(c.batch * c.L * row), 5);
        std::vector<float> out(size_t(c.batch * c.L * c.heads * D));
        cpu::AttentionArgs a;
        a.batch = c.batch;
        a.heads = c.heads;
        a.lq = c.L;
        a.lk = c.L;
        a.dim = D;
        auto view = [&](int part) { return cpu::AttnView{qkv.data() + part * c.heads * D, c.L * row, D, row}; };
        a.q = view(0);
        a.k = view(1);
        a.v = view(2);
        a.scale = 0.125f;
        a.out = out.data();
        a.o_s_batch = c.L * c.heads * D;
        a.o_s_head = D;
        a.o_s_tok = c.heads * D;
        const double gflop = 4.0 * double(c.batch * c.heads) * double(c.L) * double(c.L) * double(D) * 1e-9;
        for (int th : thread_counts) {
            cpu::set_threads(th);
            double s = best_time(reps, [&] { cpu::attention(a); });
            rows.push_back({"attention", strfmt("%s B%lld H%lld L%lld d64", c.name, (long long)c.batch,
                                                (long long)c.heads, (long long)c.L),
                            "f32", "f32", th, s, gflop});
        }
    }
    const double peak = cpu::peak_gflops_per_core(isa);
    std::printf("\n| kernel | shape | weights | path | threads | ms | GFLOP/s | %% of est. f32 peak |\n|---|---|---|---|---:|---:|---:|---:|\n");
    for (const Row& r : rows) {
        const double gfs = r.gflop / r.seconds;
        std::printf("| %s | %s | %s | %s | %d | %.2f | %.1f | %.0f%% |\n", r.kernel.c_str(), r.shape.c_str(), r.type.c_str(),
                    r.path.c_str(), r.threads, r.seconds * 1e3, gfs,
                    peak > 0 ? 100.0 * gfs / (peak * cpu::peak_cores(r.threads)) : 0.0);
    }
    return 0;
}
