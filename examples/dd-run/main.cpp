// dd-run: metric depth for every view of one or more clips (clip.json files or directories of
// them). Sits on the C API (dd.h); clip.json parsing and output writers are the pipeline's.
// Exit codes: 0 ok, 1 other failure, 2 bad input (usage, clip), 3 model problem, 130 interrupted.
#include <dirent.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "api/raw_clip_bridge.h"
#include "cli_args.h"
#include "dd.h"
#include "out_folder.h"
#include "outputs.h"
#include "pipeline/clip_json.h"
#include "progress.h"
#include "tensor/error.h"

namespace {

enum Exit { kOk = 0, kFailure = 1, kBadInput = 2, kBadModel = 3, kInterrupted = 130 };

struct Options {
    std::vector<std::string> inputs;
    std::string model, out;
    int threads = 0;
    bool no_lidar = false, quiet = false, json = false;
    double lidar_keep = 1.0;
    uint32_t seed = 0;
    dd_mode mode = DD_MODE_AUTO;
    dd_backend backend = DD_BACKEND_AUTO;
    dd_precision precision = DD_PRECISION_AUTO;
    int gpu = -1;  // -1: not given (device 0)
};

void usage(FILE* f) {
    std::fputs(
        "usage: dd-run CLIP.json|DIR [...] [--model F.gguf] [--out DIR] [--backend B] [--precision P]\n"
        "              [--gpu N] [--threads N] [--mode M] [--no-lidar] [--lidar-keep F --seed S]\n"
        "              [--quiet] [--json]\n"
        "Metric depth for every view of each clip (docs/clip-json.md describes clip.json).\n"
        "  --model F      GGUF model (default: the clip's \"model\", else the best file in gguf-weights/)\n"
        "  --out DIR      output folder (default: dd-out/ beside the clip.json; with several clips,\n"
        "                 one sub-folder per clip). It is replaced as a whole when the clip is done,\n"
        "                 so it must be new, empty or an earlier dd-run output\n"
        "  --backend B    auto|cpu|cuda (default auto: cuda when this build has it and a GPU is\n"
        "                 present, else cpu)\n"
        "  --precision P  auto|f32|bf16|f16 (default auto: f32 on the CPU, bf16 on CUDA as the\n"
        "                 upstream runner; the CPU has f32 and bf16)\n"
        "  --gpu N        CUDA device index (default 0)\n"
        "  --threads N    CPU threads (default: all cores)\n"
        "  --mode M       auto|drivingdepth|da3-roe|da3 (default auto: drivingdepth when the model has\n"
        "                 the adapter and the clip has LiDAR)\n"
        "  --no-lidar     ignore the clip's LiDAR (da3 mode)\n"
        "  --lidar-keep F keep a fraction F of the LiDAR points, chosen with --seed S (default 0)\n"
        "  --quiet        no progress output;  --json  progress as JSON lines on stderr\n"
        "Exit codes: 0 ok, 2 bad input, 3 model problem, 130 interrupted (Ctrl-C: the clip running\n"
        "is dropped, nothing of it written; a second Ctrl-C ends at once), 1 anything else.\n",
        f);
}

bool is_dir(const std::string& p) {
    struct stat st{};
    return stat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

std::string dirname_of(const std::string& p) {
    const size_t s = p.find_last_of('/');
    return s == std::string::npos ? "." : p.substr(0, s);
}

std::string stem_of(const std::string& p) {
    std::string b = p.substr(p.find_last_of('/') + 1);
    const size_t dot = b.find_last_of('.');
    return dot == std::string::npos ? b : b.substr(0, dot);
}

// A directory contributes its *.json files (sorted).
std::vector<std::string> expand_inputs(const std::vector<std::string>& inputs) {
    std::vector<std::string> clips;
    for (const std::string& in : inputs) {
        if (!is_dir(in)) {
            clips.push_back(in);
            continue;
        }
        std::vector<std::string> found;
        if (DIR* d = opendir(in.c_str())) {
            while (dirent* e = readdir(d)) {
                const std::string n = e->d_name;
                if (n.size() > 5 && n.compare(n.size() - 5, 5, ".json") == 0) found.push_back(in + "/" + n);
            }
            closedir(d);
        }
        if (found.empty()) dd::fail("%s: no .json clip files in this folder", in.c_str());
        std::sort(found.begin(), found.end());
        clips.insert(clips.end(), found.begin(), found.end());
    }
    return clips;
}

// gguf-weights/ next to the working directory or the binary's source tree: prefer DrivingDepth
// models over DA3-only ones, then the larger (higher-precision) file.
std::string find_default_model() {
    std::vector<std::string> dirs = {"gguf-weights"};
    char exe[4096] = {0};
    if (readlink("/proc/self/exe", exe, sizeof exe - 1) > 0) dirs.push_back(dirname_of(dirname_of(dirname_of(exe))) + "/gguf-weights");
    std::string best;
    long long best_score = -1;
    for (const std::string& dir : dirs) {
        DIR* d = opendir(dir.c_str());
        if (!d) continue;
        while (dirent* e = readdir(d)) {
            const std::string n = e->d_name;
            if (n.size() < 6 || n.compare(n.size() - 5, 5, ".gguf") != 0) continue;
            struct stat st{};
            const std::string p = dir + "/" + n;
            if (stat(p.c_str(), &st) != 0) continue;
            const long long score = (n.find("drivingdepth") != std::string::npos ? (1LL << 50) : 0) + st.st_size;
            if (score > best_score) {
                best_score = score;
                best = p;
            }
        }
        closedir(d);
        if (!best.empty()) break;
    }
    return best;
}

int exit_for(dd_status s) {
    switch (s) {
    case DD_OK: return kOk;
    case DD_ERR_INVALID_ARGUMENT:
    case DD_ERR_INPUT: return kBadInput;
    case DD_ERR_MODEL:
    case DD_ERR_BACKEND: return kBadModel;
    default: return kFailure;
    }
}

// Ctrl-C / SIGTERM: the running clip is cancelled at the next progress report and nothing of
// it is written; a second signal ends the process at once (the handler resets itself).
volatile sig_atomic_t g_interrupted = 0;
void on_signal(int) { g_interrupted = 1; }

void catch_interrupts() {
    struct sigaction sa{};
    sa.sa_handler = on_signal;
    sa.sa_flags = SA_RESETHAND;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
}

struct ProgressBridge {
    Progress* p;
    static int call(const char* stage, float fraction, void* user) {
        static_cast<ProgressBridge*>(user)->p->update(stage, fraction);
        return g_interrupted ? 0 : 1;
    }
};

// Every file a run of this clip reads, none of which its output folder may hold.
std::vector<std::string> files_read(const dd::ClipJsonInfo& info, const RunContext& base) {
    std::vector<std::string> files = {info.path, base.model_path};
    files.insert(files.end(), info.image_paths.begin(), info.image_paths.end());
    files.insert(files.end(), info.lidar_paths.begin(), info.lidar_paths.end());
    files.insert(files.end(), info.sparse_depth_paths.begin(), info.sparse_depth_paths.end());
    return files;
}

int run_one(const std::string& clip_path, const std::string& out_dir, dd_model* model, const RunContext& base,
            const Options& o, Progress& progress) {
    dd::ClipJsonInfo info;
    dd::ClipLoadOptions lo;
    lo.lidar = !o.no_lidar;
    dd::RawClip raw;
    try {
        raw = dd::load_clip_json(clip_path, lo, &info);
        if (o.lidar_keep < 1.0) keep_lidar_fraction(raw, o.lidar_keep, o.seed);
        check_out_folder(out_dir, files_read(info, base));
    } catch (const dd::Error& e) {
        progress.error(e.what());
        return kBadInput;
    }
    CClip c = to_c_clip(raw);
    ProgressBridge bridge{&progress};
    dd_run_params rp = dd_run_default_params();
    rp.mode = o.mode;
    rp.progress = &ProgressBridge::call;
    rp.progress_user = &bridge;
    dd_result* res = nullptr;
    const dd_status st = dd_run(model, &c.clip, &rp, &res);
    if (st == DD_ERR_CANCELLED) {
        progress.error(clip_path + ": interrupted; nothing of it was written");
        return kInterrupted;
    }
    if (st != DD_OK) {
        progress.error(clip_path + ": " + dd_last_error());
        return exit_for(st);
    }
    const char* modes[] = {"auto", "drivingdepth", "da3-roe", "da3"};
    progress.note(std::string("mode ") + modes[dd_result_mode(res)] + " (" + dd_result_mode_reason(res) + "), scale " +
                  std::to_string(dd_result_scale(res)));
    RunContext ctx = base;
    ctx.raw = &raw;
    ctx.info = &info;
    try {
        check_out_folder(out_dir, files_read(info, base));  // again: the run took a while
        replace_out_folder(out_dir, [&](const std::string& folder) { write_clip_outputs(folder, res, ctx); });
    } catch (const dd::Error& e) {
        dd_result_free(res);
        progress.error(e.what());
        return kFailure;
    }
    progress.note("outputs: " + out_dir);
    progress.finish_clip(dd_result_seconds(res));
    if (!o.quiet && !o.json) std::printf("%s\n", out_dir.c_str());
    dd_result_free(res);
    return kOk;
}

// Each clip's output folder: --out (default dd-out/ beside the clip.json), with one
// sub-folder per clip, named after the clip file, when there are several. Two clips that would
// share one are refused up front.
std::vector<std::string> out_folders(const std::vector<std::string>& clips, const std::string& out) {
    std::vector<std::string> outs;
    for (const std::string& clip : clips) {
        std::string dir = out.empty() ? dirname_of(clip) + "/dd-out" : out;
        if (clips.size() > 1) dir += "/" + stem_of(clip);
        dir = resolve_out_folder(dir);
        for (size_t k = 0; k < outs.size(); ++k)
            if (outs[k] == dir)
                dd::fail("%s and %s would both write to %s (with several clips each gets a sub-folder named after "
                         "its file); rename one, or run them separately",
                         clips[k].c_str(), clip.c_str(), dir.c_str());
        outs.push_back(dir);
    }
    return outs;
}

} // namespace

int main(int argc, char** argv) {
    Options o;
    dd::cli::Args args("dd-run", argc, argv);
    while (args.next()) {
        const std::string& a = args.arg();
        if (a == "--help" || a == "-h") { usage(stdout); return kOk; }
        else if (a == "--model") o.model = args.value();
        else if (a == "--out") {
            o.out = args.value();
            if (o.out.empty()) args.fail("--out needs a folder name");
        }
        else if (a == "--threads") o.threads = int(args.integer(0, 4096));
        else if (a == "--gpu") o.gpu = int(args.integer(0, 255));
        else if (a == "--backend") {
            const std::string b = args.value();
            if (b == "auto") o.backend = DD_BACKEND_AUTO;
            else if (b == "cpu") o.backend = DD_BACKEND_CPU;
            else if (b == "cuda") o.backend = DD_BACKEND_CUDA;
            else args.fail("--backend must be auto, cpu or cuda");
        } else if (a == "--precision") {
            const std::string pr = args.value();
            if (pr == "auto") o.precision = DD_PRECISION_AUTO;
            else if (pr == "f32") o.precision = DD_PRECISION_F32;
            else if (pr == "bf16") o.precision = DD_PRECISION_BF16;
            else if (pr == "f16") o.precision = DD_PRECISION_F16;
            else args.fail("--precision must be auto, f32, bf16 or f16");
        } else if (a == "--no-lidar") o.no_lidar = true;
        else if (a == "--quiet") o.quiet = true;
        else if (a == "--json") o.json = true;
        else if (a == "--seed") o.seed = uint32_t(args.integer(0, UINT32_MAX));
        else if (a == "--lidar-keep") {
            o.lidar_keep = args.number();
            if (!(o.lidar_keep > 0 && o.lidar_keep <= 1)) args.fail("--lidar-keep must be in (0, 1], got '" + args.arg() + "'");
        } else if (a == "--mode") {
            const std::string m = args.value();
            if (m == "auto") o.mode = DD_MODE_AUTO;
            else if (m == "drivingdepth") o.mode = DD_MODE_DRIVINGDEPTH;
            else if (m == "da3-roe") o.mode = DD_MODE_DA3_ROE;
            else if (m == "da3") o.mode = DD_MODE_DA3;
            else args.fail("--mode must be auto, drivingdepth, da3-roe or da3");
        } else if (args.is_option()) {
            args.fail("unknown option '" + a + "' (see dd-run --help)");
        } else {
            o.inputs.push_back(a);
        }
    }
    // From here on every error is one line through `progress`: a JSON event with --json.
    Progress progress(o.quiet ? ProgressStyle::Quiet : o.json ? ProgressStyle::Json
                                                              : isatty(2) ? ProgressStyle::Bar : ProgressStyle::Lines);
    if (o.inputs.empty()) {
        progress.error("no clip given: dd-run CLIP.json|DIR [...] (see dd-run --help)");
        return kBadInput;
    }
    std::vector<std::string> clips, outs;
    try {
        clips = expand_inputs(o.inputs);
        outs = out_folders(clips, o.out);
    } catch (const dd::Error& e) {
        progress.error(e.what());
        return kBadInput;
    }
    // The model: --model, else the first clip's "model", else gguf-weights/.
    std::string model_path = o.model;
    if (model_path.empty()) {
        try {
            dd::ClipJsonInfo info;
            dd::ClipLoadOptions lo;
            lo.lidar = false;
            dd::load_clip_json(clips[0], lo, &info);
            model_path = info.model;
        } catch (const dd::Error& e) {
            progress.error(e.what());
            return kBadInput;
        }
    }
    if (model_path.empty()) model_path = find_default_model();
    if (model_path.empty()) {
        progress.error("no model given: pass --model F.gguf, set \"model\" in the clip.json, or put a GGUF file in "
                       "gguf-weights/ (gguf-weights/README.md explains how to download and convert the real weights)");
        return kBadModel;
    }
    dd_model_params mp = dd_model_default_params();
    mp.n_threads = o.threads;
    mp.backend = o.backend;
    mp.precision = o.precision;
    mp.gpu_device = o.gpu < 0 ? 0 : o.gpu;
    dd_model* model = nullptr;
    if (dd_model_load(model_path.c_str(), &mp, &model) != DD_OK) {
        progress.error(dd_last_error());
        return kBadModel;
    }
    RunContext base;
    base.model_path = model_path;
    std::memset(&base.model, 0, sizeof base.model);
    base.model.struct_size = sizeof base.model;
    dd_model_get_info(model, &base.model);
    base.backend = base.model.backend;
    base.threads = o.threads;
    progress.note("model " + model_path + " (" + base.model.weight_type + (base.model.has_adapter ? ", DrivingDepth" : ", DA3 only") +
                  ") on " + base.backend);
    if (o.gpu >= 0 && base.backend.compare(0, 4, "cuda") != 0)
        progress.note("--gpu " + std::to_string(o.gpu) + " has no effect: the model runs on " + base.backend);
    const unsigned cores = std::thread::hardware_concurrency();
    if (cores > 0 && unsigned(o.threads) > cores)
        progress.note("--threads " + std::to_string(o.threads) + " is more than the " + std::to_string(cores) +
                      " CPUs here; more threads than CPUs slow the run down");

    int worst = kOk;
    catch_interrupts();
    for (size_t i = 0; i < clips.size() && !g_interrupted; ++i) {
        progress.start_clip(clips[i], int(i) + 1, int(clips.size()));
        const int rc = run_one(clips[i], outs[i], model, base, o, progress);
        if (rc != kOk && (worst == kOk || rc == kInterrupted)) worst = rc;
        if (g_interrupted && rc == kOk) {  // arrived while the outputs were written
            progress.error("interrupted after " + clips[i] + " was written");
            worst = kInterrupted;
        }
    }
    dd_model_free(model);
    return worst;
}
