// dd-run end to end on the drivingdepth-tiny clip written as a clip.json (PNG images, poses,
// per-view LiDAR depth maps as .npy): outputs against the upstream fixture and, bit for bit,
// against the C API on the same clip; every bad-input class with its message and exit code.
#include <doctest/doctest.h>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "api/raw_clip_bridge.h"
#include "dd.h"
#include "pipeline/clip_json.h"
#include "pipeline/image_write.h"
#include "pipeline/npy.h"
#include "tensor/backend.h"
#include "tensor/gguf.h"
#include "tensor/safetensors.h"
#include "test_util.h"
#include "tiny_clip_util.h"

using nlohmann::json;

namespace {

std::string tiny_model() { return ddtest::build_dir() + "/gguf/drivingdepth-tiny-f32.gguf"; }

using ddtest::write_tiny_clip;

// The tiny model rewritten without tensor `drop`, with the int32 key `key` set to `value` and
// the F32 tensor `poison` all NaN.
void rewrite_model(const std::string& out, const std::string& drop, const std::string& key, int32_t value,
                   const std::string& poison = "") {
    auto in = dd::GgufFile::open(tiny_model());
    dd::GgufWriter w;
    for (const dd::GgufKv& kv : in->kvs())
        if (kv.key == key) w.set_i32(key, value);
        else w.copy_kv(kv);
    std::vector<float> nan;
    for (const dd::GgufTensor& t : in->tensors()) {
        if (t.name == drop) continue;
        if (t.name != poison) {
            w.add_tensor(t.name, t.type, t.n_dims, t.ne, t.data);
            continue;
        }
        REQUIRE(t.type == dd::DType::F32);
        nan.assign(size_t(t.n_elements), NAN);
        w.add_tensor(t.name, t.type, t.n_dims, t.ne, nan.data());
    }
    w.write(out);
}

std::vector<float> read_npy(const std::string& path, size_t n) {
    std::ifstream f(path, std::ios::binary);
    std::vector<char> bytes((std::istreambuf_iterator<char>(f)), {});
    REQUIRE(bytes.size() >= n * 4);
    std::vector<float> v(n);
    std::memcpy(v.data(), bytes.data() + bytes.size() - n * 4, n * 4);
    return v;
}

} // namespace

TEST_CASE("dd-run on the tiny clip: outputs, upstream agreement, and the C API bit for bit") {
    const ddtest::TempDir scratch("dd-run-test");
    REQUIRE(!scratch.path.empty());
    const std::string& dir = scratch.path;
    write_tiny_clip(dir);
    std::string out;
    const int rc = ddtest::run_command(ddtest::tool("dd-run") + " " + dir + "/clip.json --model " + tiny_model() + " --backend cpu --threads 2", &out);
    INFO(out);
    REQUIRE(rc == 0);
    const std::string res = dir + "/dd-out";
    json summary = json::parse(std::ifstream(res + "/summary.json"));
    CHECK(summary["mode"] == "drivingdepth");
    CHECK(summary["backend"] == "cpu");
    CHECK(summary["samples"].size() == 12);
    CHECK(summary["metrics_avg"]["n_samples"] == 12);
    for (const char* f : {"/points.ply", "/depth/CAM_FRONT_0.png", "/depth_vis/CAM_FRONT_0.png", "/sky_mask/CAM_BACK_1.png",
                          "/pix_scale/CAM_FRONT_LEFT_1.png", "/confidence/CAM_FRONT_LEFT_1.png"}) {
        struct stat st{};
        CHECK_MESSAGE(stat((res + f).c_str(), &st) == 0, f);
    }
    // Against upstream: the network is exact (dd-parity), here the difference is the packer's
    // choice among equidistant LiDAR candidates (tiny README), so compare robustly.
    auto expected = dd::SafetensorsFile::open(ddtest::data_dir() + "/drivingdepth-tiny/expected.safetensors");
    const auto ref = expected->to_floats("output.depth");
    const float sg_ref = expected->to_floats("output.scale_factor")[0];
    CHECK(std::fabs(summary["scale_factor"].get<float>() - sg_ref) / sg_ref < 1e-4);
    const char* cams[] = {"CAM_FRONT_LEFT", "CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_BACK_RIGHT", "CAM_BACK", "CAM_BACK_LEFT"};
    std::vector<double> rel;
    std::vector<std::vector<float>> ours;
    for (int s = 0; s < 12; ++s) {
        ours.push_back(read_npy(res + "/depth/" + cams[s % 6] + "_" + std::to_string(s / 6) + ".npy", 42 * 70));
        for (int i = 0; i < 42 * 70; ++i) rel.push_back(std::fabs(ours.back()[size_t(i)] - ref[size_t(s * 2940 + i)]) / ref[size_t(s * 2940 + i)]);
    }
    std::sort(rel.begin(), rel.end());
    CHECK(rel[rel.size() / 2] < 1e-4);        // median
    CHECK(rel[rel.size() * 99 / 100] < 1e-2); // 99th percentile: pixels near the tied LiDAR samples

    // The C API on the same clip gives the same bits.
    dd::ClipJsonInfo info;
    dd::RawClip raw = dd::load_clip_json(dir + "/clip.json", dd::ClipLoadOptions{}, &info);
    CClip c = to_c_clip(raw);
    dd_model_params mp = dd_model_default_params();
    mp.n_threads = 2;
    dd_model* m = nullptr;
    REQUIRE(dd_model_load(tiny_model().c_str(), &mp, &m) == DD_OK);
    dd_result* r = nullptr;
    REQUIRE(dd_run(m, &c.clip, nullptr, &r) == DD_OK);
    for (int s = 0; s < 12; ++s) CHECK(std::memcmp(dd_result_depth(r, s), ours[size_t(s)].data(), 42 * 70 * 4) == 0);
    dd_result_free(r);
    dd_model_free(m);

    // The CPU's bf16 precision on the same clip: close to f32, and not the same numbers.
    mp.precision = DD_PRECISION_BF16;
    REQUIRE(dd_model_load(tiny_model().c_str(), &mp, &m) == DD_OK);
    REQUIRE(dd_run(m, &c.clip, nullptr, &r) == DD_OK);
    std::vector<double> diff;
    for (int s = 0; s < 12; ++s) {
        const float* d16 = dd_result_depth(r, s);
        for (int i = 0; i < 42 * 70; ++i) diff.push_back(std::fabs(d16[i] - ours[size_t(s)][size_t(i)]) / ours[size_t(s)][size_t(i)]);
    }
    std::sort(diff.begin(), diff.end());
    INFO("bf16 against f32 depth: median relative difference " << diff[diff.size() / 2]);
    CHECK(diff[diff.size() / 2] > 1e-5);
    CHECK(diff[diff.size() / 2] < 1e-2);
    dd_result_free(r);
    dd_model_free(m);
}

TEST_CASE("dd-run without LiDAR on a model without a camera decoder explains itself (exit 3)") {
    const ddtest::TempDir scratch("dd-run-test");
    REQUIRE(!scratch.path.empty());
    const std::string& dir = scratch.path;
    write_tiny_clip(dir);
    std::string out;
    CHECK(ddtest::run_command(ddtest::tool("dd-run") + " " + dir + "/clip.json --no-lidar --quiet --model " + tiny_model(), &out) == 3);
    CHECK(out.find("the clip has no LiDAR and the model has no camera decoder") != std::string::npos);
    struct stat st{};
    CHECK(stat((dir + "/dd-out").c_str(), &st) != 0);  // no partial outputs
}

TEST_CASE("dd-run bad input: one clear message naming file and field, exit 2 or 3") {
    const ddtest::TempDir scratch("dd-run-test");
    REQUIRE(!scratch.path.empty());
    const std::string& dir = scratch.path;
    const json good = write_tiny_clip(dir);
    auto run_with = [&](const json& clip, const std::string& extra = "") {
        ddtest::write_text(dir + "/bad.json", clip.dump());
        std::string out;
        const int rc = ddtest::run_command(ddtest::tool("dd-run") + " " + dir + "/bad.json --quiet " + (extra.empty() ? "--model " + tiny_model() : extra), &out);
        return std::make_pair(rc, out);
    };
    auto expect = [&](std::pair<int, std::string> got, int code, const std::string& msg) {
        INFO(got.second);
        CHECK(got.first == code);
        CHECK(got.second.find(msg) != std::string::npos);
    };
    {
        ddtest::write_text(dir + "/bad.json", "{\"version\": 1, \"cameras\": [");
        std::string out;
        const int rc = ddtest::run_command(ddtest::tool("dd-run") + " " + dir + "/bad.json --quiet --model " + tiny_model(), &out);
        CHECK(rc == 2);
        CHECK(out.find("bad.json") != std::string::npos);
    }
    json j = good;
    j["frames"][0]["views"][1].erase("K");
    expect(run_with(j), 2, "frames[0].views[1].K");
    j = good;
    j["frames"][1]["views"][2]["K"] = json::array({1, 2, 3});
    expect(run_with(j), 2, "frames[1].views[2].K");
    j = good;
    j["frames"][0]["views"][0]["image"] = "missing.png";
    expect(run_with(j), 2, "missing.png");
    ddtest::write_text(dir + "/corrupt.png", "not a png at all");
    j = good;
    j["frames"][0]["views"][3]["image"] = "corrupt.png";
    expect(run_with(j), 2, "corrupt.png");
    j = good;
    j["frames"][0]["views"][4]["sparse_depth"]["path"] = "nope.npy";
    expect(run_with(j), 2, "nope.npy");
    // One camera, one image size: frame 1 of CAM_FRONT at another size.
    {
        std::vector<uint8_t> rgb(size_t(30 * 20 * 3), 100);
        dd::write_png_rgb8(dir + "/small.png", rgb.data(), 30, 20);
    }
    j = good;
    j["frames"][1]["views"][1]["image"] = "small.png";
    expect(run_with(j), 2, "one camera, one image size");
    // A frame whose LiDAR lands in no view.
    {
        std::vector<float> zeros(42 * 70, 0.0f);
        for (int v = 0; v < 6; ++v) dd::write_npy_f32(dir + "/empty" + std::to_string(v) + ".npy", zeros.data(), {42, 70});
    }
    j = good;
    for (int v = 0; v < 6; ++v) j["frames"][1]["views"][v]["sparse_depth"]["path"] = "empty" + std::to_string(v) + ".npy";
    expect(run_with(j), 2, "frame 1: the views' sparse depth maps hold no depth in 0.1 < z < 80 m; the depth prompt needs at least one");
    // A point cloud of the wrong record size.
    ddtest::write_text(dir + "/bad.pcd.bin", std::string(32, '\0'));
    j = good;
    for (auto& f : j["frames"]) {
        for (auto& v : f["views"]) v.erase("sparse_depth");
        f["lidar"] = {{"points", "bad.pcd.bin"}, {"format", "nuscenes_pcd_bin"},
                      {"sensor_to_world", {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}}};
    }
    expect(run_with(j), 2, "size 32 bytes is not a multiple of the 20-byte nuscenes_pcd_bin record");
    // Model problems: not a GGUF file, a truncated one.
    ddtest::write_text(dir + "/model.gguf", "this is not a model");
    expect(run_with(good, "--model " + dir + "/model.gguf"), 3, dir + "/model.gguf");
    {
        std::ifstream src(tiny_model(), std::ios::binary);
        std::vector<char> bytes((std::istreambuf_iterator<char>(src)), {});
        std::ofstream(dir + "/cut.gguf", std::ios::binary).write(bytes.data(), long(bytes.size() / 2));
    }
    expect(run_with(good, "--model " + dir + "/cut.gguf"), 3, "cut.gguf");
    // Files whose tensors do not match their own hyper-parameters are refused at load.
    rewrite_model(dir + "/lacking.gguf", "anyview.blk.1.attn.proj.weight", "", 0);
    expect(run_with(good, "--model " + dir + "/lacking.gguf"), 3,
           "dd-run: " + dir + "/lacking.gguf: missing tensor 'anyview.blk.1.attn.proj.weight', which the file's "
           "hyper-parameters call for (drivingdepth.anyview.embed_dim = 24, drivingdepth.anyview.depth = 10)\n");
    rewrite_model(dir + "/deeper.gguf", "", "drivingdepth.anyview.depth", 1000);
    expect(run_with(good, "--model " + dir + "/deeper.gguf"), 3,
           "dd-run: " + dir + "/deeper.gguf: missing tensor 'anyview.blk.10.norm1.weight', which the file's "
           "hyper-parameters call for (drivingdepth.anyview.embed_dim = 24, drivingdepth.anyview.depth = 1000)\n");
    rewrite_model(dir + "/nan.gguf", "", "", 0, "anyview.blk.0.norm1.weight");
    expect(run_with(good, "--model " + dir + "/nan.gguf"), 3,
           "dd-run: " + dir + "/bad.json: the network's relative depth holds 35280 NaN or infinite values of 35280; the "
           "model file's weights are probably damaged\n");
    rewrite_model(dir + "/patch.gguf", "", "drivingdepth.anyview.patch", 7);
    expect(run_with(good, "--model " + dir + "/patch.gguf"), 3,
           "dd-run: " + dir + "/patch.gguf: tensor 'anyview.patch_embed.proj.weight' has shape [14, 14, 3, 24], but the "
           "file's hyper-parameters (drivingdepth.anyview.embed_dim = 24, drivingdepth.anyview.patch = 7) give [7, 7, 3, 24]\n");
    expect(run_with(good, "--model " + tiny_model() + " --mode da3"), 3, "mode da3 needs the official camera decoder");
    // Backend and precision choices.
    expect(run_with(good, "--model " + tiny_model() + " --backend gpu"), 2, "dd-run: --backend must be auto, cpu or cuda");
    expect(run_with(good, "--model " + tiny_model() + " --precision f64"), 2,
           "dd-run: --precision must be auto, f32, bf16 or f16");
    expect(run_with(good, "--model " + tiny_model() + " --backend cpu --precision f16"), 3,
           "dd-run: dd_model_load: the cpu backend computes in f32 or bf16 (precision f16 needs CUDA)");
    if (!dd::cuda_available(nullptr))
        expect(run_with(good, "--model " + tiny_model() + " --backend cuda"), 3, "dd-run: dd_model_load: CUDA backend unavailable: ");
    struct stat st{};
    CHECK(stat((dir + "/dd-out").c_str(), &st) != 0);
    std::string out;
    CHECK(ddtest::run_command(ddtest::tool("dd-run") + " --bogus", &out) == 2);
    CHECK(out.find("unknown option '--bogus'") != std::string::npos);
}

TEST_CASE("dd-run replaces only an output folder it wrote, and never one that holds an input") {
    const ddtest::TempDir scratch("dd-run-test");
    const std::string& dir = scratch.path;
    write_tiny_clip(dir);
    const std::string run = ddtest::tool("dd-run") + " " + dir + "/clip.json --quiet --threads 2 --model " + tiny_model();
    auto expect = [&](const std::string& extra, int code, const std::string& msg) {
        std::string out;
        const int rc = ddtest::run_command(run + " " + extra, &out);
        INFO(extra << "\n" << out);
        CHECK(rc == code);
        CHECK(out == msg + "\n");
    };
    const std::string reads = ", which this run reads; dd-run replaces its output folder as a whole, so choose another --out";
    expect("--out " + dir, 2, "dd-run: " + dir + ": the output folder holds " + dir + "/clip.json" + reads);
    const std::string up = std::filesystem::path(dir).parent_path().string();
    expect("--out " + dir + "/..", 2, "dd-run: " + up + ": the output folder holds " + dir + "/clip.json" + reads);
    // Through a link: the folder checked is the folder that would be replaced.
    std::filesystem::create_directories(dir + "/deep/er");
    std::filesystem::create_directory_symlink(dir + "/deep/er", dir + "/link");
    expect("--out " + dir + "/link/../..", 2, "dd-run: " + dir + ": the output folder holds " + dir + "/clip.json" + reads);
    ddtest::write_text(dir + "/notes.txt", "keep me");
    expect("--out " + dir + "/notes.txt", 2,
           "dd-run: " + dir + "/notes.txt: exists and is not a folder; --out names the folder dd-run writes (and replaces)");
    expect("--out " + dir + "/notes.txt/sub", 2,
           "dd-run: " + dir + "/notes.txt/sub: cannot create the output folder: " + dir + "/notes.txt is not a folder");
    std::filesystem::create_directories(dir + "/mine");
    ddtest::write_text(dir + "/mine/notes.txt", "keep me");
    expect("--out " + dir + "/mine", 2,
           "dd-run: " + dir + "/mine: the folder exists and holds files dd-run did not write (no dd-run summary.json); "
           "dd-run replaces its output folder as a whole, so choose a new or empty folder, or remove this one");
    CHECK(ddtest::read_bytes(dir + "/mine/notes.txt").size() == 7);
    CHECK(ddtest::read_bytes(dir + "/notes.txt").size() == 7);

    // A new folder (with a trailing slash), then the same folder again: replaced. A temporary
    // that a killed run left beside it goes; one of a live process (this one) stays.
    const pid_t dead = fork();
    if (dead == 0) _exit(0);
    REQUIRE(dead > 0);
    waitpid(dead, nullptr, 0);
    const std::string killed = dir + "/res.partial-" + std::to_string(dead);
    ddtest::write_text(killed + "/depth/x.png", "left by a killed run");
    ddtest::write_text(dir + "/res.partial-" + std::to_string(getpid()) + "/x", "a live run's");
    ddtest::write_text(killed + "-backup/x", "a user's folder");   // not dd-run's name
    ddtest::write_text(killed + "0/summary.json", "{}");           // a finished output (a clip's sub-folder)
    std::string out;
    REQUIRE(ddtest::run_command(run + " --out " + dir + "/res/", &out) == 0);
    CHECK(!std::filesystem::exists(killed));
    CHECK(std::filesystem::exists(killed + "-backup/x"));
    CHECK(std::filesystem::exists(killed + "0/summary.json"));
    REQUIRE(std::filesystem::exists(dir + "/res.partial-" + std::to_string(getpid()) + "/x"));
    std::filesystem::remove_all(dir + "/res.partial-" + std::to_string(getpid()));
    std::filesystem::remove_all(killed + "-backup");
    std::filesystem::remove_all(killed + "0");
    CHECK(std::filesystem::exists(dir + "/res/summary.json"));
    ddtest::write_text(dir + "/res/stale.txt", "from before");
    REQUIRE(ddtest::run_command(run + " --out " + dir + "/res", &out) == 0);
    CHECK(std::filesystem::exists(dir + "/res/summary.json"));
    CHECK(!std::filesystem::exists(dir + "/res/stale.txt"));
    for (const auto& e : std::filesystem::directory_iterator(dir))
        CHECK_MESSAGE(e.path().filename().string().find(".partial") == std::string::npos, e.path());
    // A link as --out is written through: the folder it points to gets the outputs.
    std::filesystem::create_directory_symlink(dir + "/res", dir + "/res-link");
    ddtest::write_text(dir + "/res/stale.txt", "from before");
    REQUIRE(ddtest::run_command(run + " --out " + dir + "/res-link", &out) == 0);
    CHECK(std::filesystem::is_symlink(dir + "/res-link"));
    CHECK(std::filesystem::exists(dir + "/res/summary.json"));
    CHECK(!std::filesystem::exists(dir + "/res/stale.txt"));

    // Two clips that would share a sub-folder are refused before anything runs.
    std::filesystem::create_directories(dir + "/b");
    std::filesystem::copy_file(dir + "/clip.json", dir + "/b/clip.json");
    CHECK(ddtest::run_command(ddtest::tool("dd-run") + " " + dir + "/clip.json " + dir + "/b/clip.json --quiet --out " +
                                  dir + "/two --model " + tiny_model(), &out) == 2);
    CHECK(out == "dd-run: " + dir + "/clip.json and " + dir + "/b/clip.json would both write to " + dir +
                     "/two/clip (with several clips each gets a sub-folder named after its file); rename one, or run "
                     "them separately\n");
    CHECK(!std::filesystem::exists(dir + "/two"));
    // Several clips fill one sub-folder each; that parent is not one clip's output folder.
    std::filesystem::copy_file(dir + "/clip.json", dir + "/other.json");
    REQUIRE(ddtest::run_command(ddtest::tool("dd-run") + " " + dir + "/clip.json " + dir + "/other.json --quiet --out " +
                                    dir + "/two --threads 2 --model " + tiny_model(), &out) == 0);
    CHECK(std::filesystem::exists(dir + "/two/clip/summary.json"));
    CHECK(std::filesystem::exists(dir + "/two/other/summary.json"));
    expect("--out " + dir + "/two", 2,
           "dd-run: " + dir + "/two: the folder holds the outputs of several clips, one sub-folder each; give one of "
           "those sub-folders as --out, or a new or empty folder");

    // With --json the one error line is a JSON event.
    CHECK(ddtest::run_command(ddtest::tool("dd-run") + " " + dir + "/clip.json --json --out " + dir + " --model " + tiny_model(),
                              &out) == 2);
    const std::string last = out.substr(out.rfind('\n', out.size() - 2) + 1);
    const json ev = json::parse(last);
    CHECK(ev["event"] == "error");
    CHECK(ev["message"] == dir + ": the output folder holds " + dir + "/clip.json" + reads);
    // A message quoting a byte that is not UTF-8 is still one JSON line (U+FFFD in its place).
    ddtest::write_text(dir + "/bytes.json", "{\"version\": 1, \"cameras\": [\"\xff\"");
    CHECK(ddtest::run_command(ddtest::tool("dd-run") + " " + dir + "/bytes.json --json --model " + tiny_model(), &out) == 2);
    const json bad = json::parse(out.substr(out.rfind('\n', out.size() - 2) + 1));
    CHECK(bad["event"] == "error");
    CHECK(bad["message"].get<std::string>().find("ill-formed UTF-8 byte; last read: '\"\xef\xbf\xbd'") != std::string::npos);
    // An error before the first clip (here: the model) is an event too, with no "clip".
    CHECK(ddtest::run_command(ddtest::tool("dd-run") + " " + dir + "/clip.json --json --model " + dir + "/none.gguf", &out) == 3);
    const json early = json::parse(out.substr(out.rfind('\n', out.size() - 2) + 1));
    CHECK(early["event"] == "error");
    CHECK(!early.contains("clip"));
    CHECK(early["message"] == dir + "/none.gguf: cannot open: No such file or directory");
}

TEST_CASE("dd-run says so when --threads is more than the CPUs, or --gpu has no GPU to pick") {
    const ddtest::TempDir scratch("dd-run-test");
    write_tiny_clip(scratch.path);
    const unsigned cores = std::thread::hardware_concurrency();
    REQUIRE(cores > 0);
    std::string out;
    REQUIRE(ddtest::run_command(ddtest::tool("dd-run") + " " + scratch.path + "/clip.json --threads " +
                                    std::to_string(cores + 1) + " --model " + tiny_model(), &out) == 0);
    CHECK(out.find("  --threads " + std::to_string(cores + 1) + " is more than the " + std::to_string(cores) +
                   " CPUs here; more threads than CPUs slow the run down\n") != std::string::npos);
    REQUIRE(ddtest::run_command(ddtest::tool("dd-run") + " " + scratch.path + "/clip.json --backend cpu --gpu 1 --model " +
                                    tiny_model(), &out) == 0);
    CHECK(out.find("  --gpu 1 has no effect: the model runs on cpu\n") != std::string::npos);
}
