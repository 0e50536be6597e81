#include "bench_model.h"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>

#include "cli_args.h"
#include "node_shapes.h"
#include "model/cam_enc.h"
#include "model/network.h"
#include "model/weight_check.h"
#include "pipeline/postprocess.h"
#include "tensor/backend.h"
#include "tensor/cpu/kernels.h"
#include "tensor/error.h"
#include "tensor/gguf.h"
#ifdef DD_WITH_CUDA
#include "tensor/cuda/cuda_backend.h"
#endif

using namespace dd;

namespace {

void fill_uniform(Tensor* t, float lo, float hi, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> d(lo, hi);
    float* p = t->f32();
    for (int64_t i = 0; i < t->nelements(); ++i) p[i] = d(rng);
}

// A ring of V cameras looking outwards, T frames moving forward 1 m each: plausible geometry
// for the pose encoding.
void fill_cameras(std::vector<float>& w2c, std::vector<float>& K, const ClipShape& c) {
    w2c.assign(size_t(c.S()) * 16, 0.0f);
    K.assign(size_t(c.S()) * 9, 0.0f);
    for (int t = 0; t < c.T; ++t)
        for (int v = 0; v < c.V; ++v) {
            const int s = t * c.V + v;
            const float a = 6.2831853f * float(v) / float(c.V);
            float* E = &w2c[size_t(s) * 16];
            // Camera z axis along (sin a, 0, cos a) in the world, y down.
            E[0] = std::cos(a); E[2] = -std::sin(a);
            E[5] = 1;
            E[8] = std::sin(a); E[10] = std::cos(a);
            E[11] = -float(t) * std::cos(a);
            E[15] = 1;
            float* k = &K[size_t(s) * 9];
            k[0] = k[4] = 0.8f * float(c.W);
            k[2] = float(c.W) / 2;
            k[5] = float(c.H) / 2;
            k[8] = 1;
        }
}

double peak_rss_gb() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return double(u.ru_maxrss) / (1024.0 * 1024.0);
}

} // namespace

int bench_model(const std::vector<std::string>& args) {
    std::string path;
    ClipShape clip;
    clip.T = 1;
    clip.V = 6;
    int threads = 0, runs = 1;
    std::string backend_name = "cpu";
    dd::cli::Args cli("dd-bench model", args);
    while (cli.next()) {
        const std::string& a = cli.arg();
        if (a == "--frames") clip.T = int(cli.integer(1, 1000));
        else if (a == "--views") clip.V = int(cli.integer(1, 1000));
        else if (a == "--threads") threads = int(cli.integer(0, 4096));
        else if (a == "--backend") backend_name = cli.value();
        else if (a == "--runs") runs = int(cli.integer(1, 1000));
        else if (cli.is_option()) cli.fail("unknown option '" + a + "'");
        else path = a;
    }
    if (path.empty())
        cli.fail("usage: dd-bench model MODEL.gguf [--frames T] [--views V] [--threads N] [--backend cpu|cpu:bf16|cuda|cuda:bf16]\n"
             "       [--runs N]  (N > 1: the first run warms up, e.g. uploads weights to the GPU; the last is reported)");
    auto t_load = std::chrono::steady_clock::now();
    auto model = GgufFile::open(path);
    const HParams hp = read_hparams(*model);
    check_model_tensors(*model, hp);
    clip.H = hp.pre.image_h;
    clip.W = hp.pre.image_w;

    Graph g;
    NetworkInputs in = make_network_inputs(g, hp, clip);
    fill_uniform(in.images, -2.0f, 2.0f, 1);
    if (in.pose) {
        std::vector<float> w2c, K;
        fill_cameras(w2c, K, clip);
        const auto pose = pose_encoding(w2c, K, clip.S(), clip.H, clip.W);
        std::memcpy(in.pose->data, pose.data(), pose.size() * sizeof(float));
    }
    if (in.sp_depth) fill_uniform(in.sp_depth, 0.0f, 1.0f, 2);
    GraphWeights weights(g, *model);
    NetworkOutputs net = build_network(weights, hp, in, clip, NetworkOptions{});
    for (Tensor* t : {net.prior_depth, net.prior_conf, net.pix_scale, net.pix_conf, net.sky})
        if (t) g.output(t);
    auto backend = make_backend(backend_name, threads);
    ComputeOptions opt;
    int last_pct = -1;
    opt.progress = [&](int done, int total, int) {
        const int pct = 100 * done / total;
        if (pct / 10 != last_pct / 10) std::fprintf(stderr, "\r  running: %3d%%", pct);
        last_pct = pct;
        return true;
    };
    const double load_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_load).count();
    auto timed_compute = [&]() {
        auto t0 = std::chrono::steady_clock::now();
        backend->compute(g, opt);
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    };
    // Timed runs without per-node timing (on a GPU it adds an event per node); the per-stage and
    // per-op tables come from one more, profiled run (the only run when --runs is 1).
    double wall = 0;
    for (int r = 0; r < runs && runs > 1; ++r) {
        wall = timed_compute();
        std::fprintf(stderr, "\n  run %d: %.3f s\n", r + 1, wall);
    }
    opt.profile = true;
    const double profiled = timed_compute();
    std::fprintf(stderr, "\n  %s: %.3f s\n", runs > 1 ? "profiled run" : "run 1", profiled);
    if (runs == 1) wall = profiled;

    // Post-processing as dd-run does it: ROE global scale to a sparse random LiDAR, sky fill.
    double post_s = 0;
    if (net.pix_scale) {
        std::vector<float> maps[4];
        Tensor* outs[4] = {net.prior_depth, net.pix_scale, net.prior_conf, net.sky};
        for (int k = 0; k < 4; ++k) {
            maps[k].resize(size_t(outs[k]->nelements()));
            backend->read(outs[k], maps[k].data());
        }
        std::vector<float> lidar(maps[0].size(), 0.0f);
        std::mt19937 rng(3);
        for (size_t i = 0; i < lidar.size(); i += 23) lidar[i] = 2.0f + float(rng() % 7800) / 100.0f;  // ~4 % of pixels
        auto t_post = std::chrono::steady_clock::now();
        NestedInputs ni;
        ni.prior_depth = maps[0].data();
        ni.pix_scale = maps[1].data();
        ni.prior_conf = maps[2].data();
        ni.sky = maps[3].data();
        ni.lidar = lidar.data();
        ni.n_images = clip.S();
        ni.height = clip.H;
        ni.width = clip.W;
        PostprocessOptions po = postprocess_options(hp.pre);
        po.roe.allow_empty = true;  // random weights may call every pixel sky
        try {
            postprocess_nested(ni, po);
        } catch (const Error& e) {  // e.g. a random model that calls every pixel sky
            std::fprintf(stderr, "  post-processing skipped: %s\n", e.what());
        }
        post_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_post).count();
    }

    std::printf("dd-bench model: %s, %d frame(s) x %d views at %dx%d, backend %s, %d threads, isa %s\n", path.c_str(),
                clip.T, clip.V, clip.W, clip.H, backend->name().c_str(), cpu::threads(), cpu::isa_name(cpu::active_isa()));
    // Rates as a share of the hardware's estimated peak (Backend::peak_flops; blank if unknown).
    const double peak = backend->peak_flops();
    auto pct = [&](double flops, double s) {
        return peak > 0 && s > 0 && flops > 0 ? strfmt("%.0f%%", 100.0 * flops / s / peak) : std::string();
    };
    std::printf("\n| stage | s | GFLOP | GFLOP/s | %% of peak |\n|---|---:|---:|---:|---:|\n");
    double total_flops = 0;
    for (const StageStats& s : backend->stage_stats()) {
        if (s.seconds == 0 && s.flops == 0) continue;
        total_flops += s.flops;
        std::printf("| %s | %.3f | %.0f | %.1f | %s |\n", s.name.c_str(), s.seconds, s.flops * 1e-9,
                    s.seconds > 0 ? s.flops * 1e-9 / s.seconds : 0.0, pct(s.flops, s.seconds).c_str());
    }
    if (post_s > 0) std::printf("| ROE + sky fill (host) | %.3f | | | |\n", post_s);
    std::printf("\n| op | count | s | GFLOP/s | %% of peak |\n|---|---:|---:|---:|---:|\n");
    std::vector<OpStats> ops = backend->stats();
    std::sort(ops.begin(), ops.end(), [](const OpStats& a, const OpStats& b) { return a.seconds > b.seconds; });
    for (const OpStats& s : ops)
        std::printf("| %s | %d | %.3f | %.1f | %s |\n", op_name(s.op), s.count, s.seconds,
                    s.seconds > 0 ? s.flops * 1e-9 / s.seconds : 0.0, pct(s.flops, s.seconds).c_str());
    print_slowest_shapes(*backend, g, pct, 20);
    const bool on_cpu = backend->name().rfind("cpu", 0) == 0;
    const bool bf16_dot = backend->name() == "cpu:bf16" && cpu::bf16_dot_active();
    if (on_cpu)
        std::printf("\nconv2d GFLOP are counted as direct convolution; the CPU runs 3x3 stride-1 ones with >= 64 input\n"
                    "channels by Winograd F(2x2,3x3), 2.25x fewer multiplies (DD_CONV=gemm turns it off)\n");
    if (backend->name() == "cpu:bf16")
        std::printf("cpu:bf16: the matmuls multiply bf16-rounded operands %s\n",
                    bf16_dot                      ? "with vdpbf16ps (AVX512_BF16)"
                    : cpu::bf16_dot_supported() ? "on the f32 kernels (DD_BF16DOT=0 or not the avx512 path: f32 speed)"
                                                  : "on the f32 kernels (no AVX512_BF16 here: f32 speed)");
    if (runs > 1) std::printf("\nprofiled run %.3f s (per-node timing on; the tables above are from it)", profiled);
    std::printf("\nwall %.3f s (load %.2f s), %.0f GFLOP, %.1f GFLOP/s; planner peak %.2f GB (%.2f GB without reuse); "
                "peak RSS %.2f GB\n",
                wall, load_s, total_flops * 1e-9, total_flops * 1e-9 / wall, backend->peak_bytes() / 1e9,
                backend->naive_bytes() / 1e9, peak_rss_gb());
    if (peak > 0)
        std::printf("est. peak %.1f GFLOP/s (%s); the whole run reached %s of it\n", peak * 1e-9,
                    on_cpu ? strfmt("%d threads on %d physical cores x %.1f, %s %s at %.0f MHz", cpu::threads(),
                                    cpu::peak_cores(cpu::threads()), peak * 1e-9 / cpu::peak_cores(cpu::threads()),
                                    cpu::isa_name(cpu::active_isa()), bf16_dot ? "bf16 dot" : "f32 FMA",
                                    cpu::clock_mhz()).c_str()
                           : "nominal: SMs x clock x the datasheet rate per SM",
                    pct(total_flops, wall).c_str());
#ifdef DD_WITH_CUDA
    if (auto* cb = dynamic_cast<cuda::CudaBackend*>(backend.get()))
        std::printf("device memory in use after the run: %.2f GB (arena, cached weights, scratch pool)\n",
                    cb->device_bytes_in_use() / 1e9);
#endif
    return 0;
}
