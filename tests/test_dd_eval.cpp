// dd-eval end to end: ground truth against itself, a depth scaled by 1.1 (with and without ROE
// alignment), PNG ground truth, sky masks, images, JSON / CSV output, and every bad input with its
// exact message and exit code 2.
#include <doctest/doctest.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "gguf_test_util.h"
#include "pipeline/image_write.h"
#include "pipeline/npy.h"

using ddtest::TempDir;

namespace {

struct Result {
    int code = -1;
    std::string out;  // stdout + stderr
};

std::string bin(const char* tool) {
    const char* d = std::getenv("DD_BIN_DIR");
    return std::string(d ? d : "build/bin") + "/" + tool;
}

Result dd_eval(const std::string& args) {
    Result r;
    FILE* p = popen((bin("dd-eval") + " " + args + " 2>&1").c_str(), "r");
    REQUIRE(p != nullptr);
    char buf[4096];
    while (size_t n = fread(buf, 1, sizeof buf, p)) r.out.append(buf, n);
    const int st = pclose(p);
    r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    return r;
}

nlohmann::json read_json(const std::string& path) {
    std::ifstream f(path);
    REQUIRE(f.good());
    return nlohmann::json::parse(f);
}

std::string read_text(const std::string& path) {
    std::ifstream f(path);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
}

constexpr int W = 4, H = 3;
// One view's ground truth: 10 valid LiDAR-like depths and 2 holes. Values below 2 m are the only
// ones whose ×1.1 error (0.1·g) stays under AbsIn02's 0.2 m: 2 of 10.
std::vector<float> gt_view(int v) {
    std::vector<float> g = {1.0f, 1.5f, 3, 5, 10, 20, 40, 60, 0, 0, 2.5f, 7};
    for (float& x : g)
        if (x > 2) x += float(v);  // views differ a little, AbsIn02 stays 2 of 10
    return g;
}

const char* kViews[] = {"CAM_A/frame0", "CAM_A/frame1", "CAM_B/frame0", "CAM_B/frame1"};

// dir/<view>.npy for every view, depth = gt_view(v) · factor (float32).
void write_set(const std::string& dir, float factor) {
    for (int v = 0; v < 4; ++v) {
        std::vector<float> d = gt_view(v);
        for (float& x : d) x *= factor;
        dd::write_npy_f32(dir + "/" + kViews[v] + ".npy", d.data(), {H, W});
    }
}

bool have_tool() { return std::filesystem::exists(bin("dd-eval")); }

} // namespace

TEST_CASE("dd-eval: ground truth against itself gives AbsRel 0 and delta1 100") {
    REQUIRE_MESSAGE(have_tool(), "dd-eval not built at " << bin("dd-eval"));
    TempDir dir;
    write_set(dir.file("gt"), 1.0f);
    const Result r = dd_eval(dir.file("gt") + " " + dir.file("gt") + " --json " + dir.file("out.json"));
    INFO(r.out);
    CHECK(r.code == 0);
    CHECK(r.out.find("dd-eval: 4 views (4 with valid ground truth), align none, cap 80 m") != std::string::npos);
    const nlohmann::json j = read_json(dir.file("out.json"));
    const nlohmann::json& m = j.at("metrics_avg");
    CHECK(m.at("absrel").get<double>() == 0.0);
    CHECK(m.at("delta1").get<double>() == 100.0);
    CHECK(m.at("delta0.5").get<double>() == 100.0);
    CHECK(m.at("absin02").get<double>() == 100.0);
    CHECK(m.at("n_samples").get<int>() == 4);
    CHECK(j.at("samples").size() == 4);
    CHECK(j.at("samples")[0].at("metrics").at("n_pixels").get<int>() == 10);
    CHECK(j.at("per_camera_metrics").contains("CAM_A"));
    CHECK(j.at("per_camera_metrics").contains("CAM_B"));
    CHECK(j.at("per_frame_idx_metrics").contains("0"));  // "frame0" → frame 0
    CHECK(j.at("per_frame_idx_metrics").contains("1"));
    CHECK(j.at("per_clip_metrics").contains("."));
}

TEST_CASE("dd-eval: depth x1.1 gives AbsRel 0.1, delta1 and delta0.5 100; --align clip / view recover 0") {
    REQUIRE(have_tool());
    TempDir dir;
    write_set(dir.file("gt"), 1.0f);
    write_set(dir.file("pred"), 1.1f);
    const std::string args = dir.file("pred") + " " + dir.file("gt");
    {
        const Result r = dd_eval(args + " --json " + dir.file("a.json") + " --csv " + dir.file("a.csv"));
        INFO(r.out);
        CHECK(r.code == 0);
        const nlohmann::json m = read_json(dir.file("a.json")).at("metrics_avg");
        // |1.1g − g|/g = 0.1 for every pixel (float32 rounding only).
        CHECK(m.at("absrel").get<double>() == doctest::Approx(0.1).epsilon(1e-6));
        // r = 1.1 < 1.25 and < √1.25 = 1.118: every pixel.
        CHECK(m.at("delta1").get<double>() == 100.0);
        CHECK(m.at("delta0.5").get<double>() == 100.0);
        // |p − g| = 0.1·g < 0.2 only for g = 1 and 1.5: 2 of 10 pixels in every view → 20 %.
        CHECK(m.at("absin02").get<double>() == doctest::Approx(20.0).epsilon(1e-6));
        const std::string csv = read_text(dir.file("a.csv"));
        CHECK(csv.rfind("scope,name,n_samples,n_pixels,absrel,delta1,delta0.5,absin02,spearman,edge_cr,rev_edge_cr,scale\n", 0) == 0);
        CHECK(csv.find("\nview,CAM_A/frame0,1,10,") != std::string::npos);
        CHECK(csv.find("\ncamera,CAM_B,2,20,") != std::string::npos);
        CHECK(csv.find("\nall,ALL,4,40,") != std::string::npos);
    }
    for (const char* mode : {"clip", "view"}) {
        INFO("align " << mode);
        const Result r = dd_eval(args + " --align " + mode + " --json " + dir.file("b.json"));
        INFO(r.out);
        CHECK(r.code == 0);
        const nlohmann::json j = read_json(dir.file("b.json"));
        const nlohmann::json& m = j.at("metrics_avg");
        CHECK(m.at("absrel").get<double>() < 1e-6);
        CHECK(m.at("delta1").get<double>() == 100.0);
        CHECK(m.at("absin02").get<double>() == 100.0);
        CHECK(j.at("samples")[0].at("scale").get<double>() == doctest::Approx(1 / 1.1).epsilon(1e-6));
        if (std::string(mode) == "clip") CHECK(j.at("clip_scales").at(".").at("n_fit").get<int>() == 40);
    }
}

TEST_CASE("dd-eval: the cap, PNG ground truth in cm, sky masks and images") {
    REQUIRE(have_tool());
    TempDir dir;
    write_set(dir.file("pred"), 1.0f);
    // GT as uint16 PNG in cm, equal to the prediction.
    for (int v = 0; v < 4; ++v) {
        std::vector<float> g = gt_view(v);
        std::vector<uint16_t> cm(g.size());
        for (size_t i = 0; i < g.size(); ++i) cm[i] = uint16_t(std::lround(g[i] * 100));
        dd::write_png_gray16(dir.file("gtpng") + "/" + kViews[v] + ".png", cm.data(), W, H);
    }
    {
        const Result r = dd_eval(dir.file("pred") + " " + dir.file("gtpng") + " --json " + dir.file("p.json"));
        INFO(r.out);
        CHECK(r.code == 0);
        const nlohmann::json m = read_json(dir.file("p.json")).at("metrics_avg");
        CHECK(m.at("absrel").get<double>() < 1e-6);
        CHECK(m.at("delta1").get<double>() == 100.0);
    }
    // --cap 30: only GT below 30 m is scored (1, 1.5, 3+v, 5+v, 10+v, 2.5, 7+v, and 20+v: 8 pixels).
    {
        const Result r = dd_eval(dir.file("pred") + " " + dir.file("pred") + " --cap 30 --json " + dir.file("c.json"));
        CHECK(r.code == 0);
        CHECK(read_json(dir.file("c.json")).at("samples")[0].at("metrics").at("n_pixels").get<int>() == 8);
        const Result off = dd_eval(dir.file("pred") + " " + dir.file("pred") + " --cap 0 --json " + dir.file("c.json"));
        CHECK(read_json(dir.file("c.json")).at("samples")[0].at("metrics").at("n_pixels").get<int>() == 10);
        CHECK(off.out.find("cap off") != std::string::npos);
    }
    // A sky mask hides a pixel with a large error; images add the gradient metrics.
    write_set(dir.file("gt"), 1.0f);
    {
        std::vector<float> bad = gt_view(0);
        bad[7] = 5;  // 60 m predicted as 5 m
        dd::write_npy_f32(dir.file("gt") + "/CAM_A/frame0.npy", bad.data(), {H, W});
    }
    std::vector<uint8_t> sky(W * H, 0), rgb(W * H * 3);
    sky[7] = 255;
    for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = uint8_t(i * 17);
    for (const char* v : kViews) {
        dd::write_png_gray8(dir.file("sky") + "/" + v + ".png", sky.data(), W, H);
        dd::write_png_rgb8(dir.file("img") + "/" + v + ".png", rgb.data(), W, H);
    }
    {
        const Result no_sky = dd_eval(dir.file("pred") + " " + dir.file("gt") + " --json " + dir.file("s.json"));
        CHECK(no_sky.code == 0);
        CHECK(read_json(dir.file("s.json")).at("metrics_avg").at("absrel").get<double>() > 0.1);
        const Result r = dd_eval(dir.file("pred") + " " + dir.file("gt") + " --sky " + dir.file("sky") + " --images " +
                                 dir.file("img") + " --per-view --json " + dir.file("s.json"));
        INFO(r.out);
        CHECK(r.code == 0);
        CHECK(r.out.find("Spearman") != std::string::npos);
        CHECK(r.out.find("view   CAM_B/frame1") != std::string::npos);
        const nlohmann::json j = read_json(dir.file("s.json"));
        CHECK(j.at("metrics_avg").at("absrel").get<double>() == 0.0);
        CHECK(j.at("samples")[0].at("metrics").at("n_pixels").get<int>() == 9);
        // Prediction and GT views are identical in CAM_A/frame1, so are the gradient inputs' depth.
        CHECK(j.at("samples")[1].at("metrics").contains("spearman"));
        CHECK(j.at("metrics_avg").contains("edge_cr"));
    }
}

TEST_CASE("dd-eval: grouping by camera, frame and clip from the view names") {
    REQUIRE(have_tool());
    TempDir dir;
    // Two clips; clipA in dd-run's frame<N>/CAMERA layout, clipB as CAMERA/FRAME.
    const char* names[] = {"clipA/frame0/CAM_A", "clipA/frame1/CAM_A", "clipA/frame1/CAM_B", "clipB/CAM_A/3"};
    for (int i = 0; i < 4; ++i) {
        const std::vector<float> g = gt_view(i);
        dd::write_npy_f32(dir.file("gt") + "/" + names[i] + ".npy", g.data(), {H, W});
        std::vector<float> p = g;
        for (float& x : p) x *= i < 3 ? 2.0f : 0.5f;  // clipA 2x too far, clipB 2x too near
        dd::write_npy_f32(dir.file("pred") + "/" + names[i] + ".npy", p.data(), {H, W});
    }
    const Result r = dd_eval(dir.file("pred") + " " + dir.file("gt") + " --align clip --json " + dir.file("g.json"));
    INFO(r.out);
    CHECK(r.code == 0);
    const nlohmann::json j = read_json(dir.file("g.json"));
    CHECK(j.at("per_camera_metrics").at("CAM_A").at("n_samples").get<int>() == 3);
    CHECK(j.at("per_camera_metrics").at("CAM_B").at("n_samples").get<int>() == 1);
    CHECK(j.at("per_frame_idx_metrics").at("1").at("n_samples").get<int>() == 2);
    CHECK(j.at("per_frame_idx_metrics").contains("3"));
    CHECK(j.at("clip_scales").at("clipA").at("scale").get<double>() == doctest::Approx(0.5).epsilon(1e-6));
    CHECK(j.at("clip_scales").at("clipB").at("scale").get<double>() == doctest::Approx(2.0).epsilon(1e-6));
    CHECK(j.at("metrics_avg").at("absrel").get<double>() < 1e-6);
}

TEST_CASE("dd-eval: bad input gives one clear message and exit code 2") {
    REQUIRE(have_tool());
    TempDir dir;
    write_set(dir.file("gt"), 1.0f);
    write_set(dir.file("pred"), 1.0f);
    const std::string pred = dir.file("pred"), gt = dir.file("gt");
    auto expect = [](const Result& r, const std::string& msg) {
        INFO(r.out);
        CHECK(r.code == 2);
        CHECK(r.out == msg + "\n");
    };
    expect(dd_eval(pred), "dd-eval: expected PRED and GT, got 1 paths (see dd-eval --help)");
    expect(dd_eval(pred + " " + gt + " --align frame"), "dd-eval: --align must be none, clip or view, got 'frame' (see dd-eval --help)");
    expect(dd_eval(pred + " " + gt + " --cap"), "dd-eval: --cap needs a value (see dd-eval --help)");
    expect(dd_eval(pred + " " + gt + " --cap -5"), "dd-eval: --cap must be a number >= 0 (metres), got '-5' (see dd-eval --help)");
    expect(dd_eval(pred + " " + gt + " --bogus"), "dd-eval: unknown option '--bogus' (see dd-eval --help)");
    expect(dd_eval(dir.file("nope") + " " + gt), "dd-eval: " + dir.file("nope") + ": prediction path does not exist");
    std::filesystem::create_directories(dir.file("empty"));
    expect(dd_eval(dir.file("empty") + " " + gt), "dd-eval: " + dir.file("empty") + ": no depth maps (.npy or .png) found");
    expect(dd_eval(pred + " " + gt + " --sky " + dir.file("nosky")), "dd-eval: " + dir.file("nosky") + ": --sky does not exist");

    // A prediction view without ground truth.
    {
        std::vector<float> d(W * H, 1.0f);
        dd::write_npy_f32(pred + "/CAM_C/frame0.npy", d.data(), {H, W});
        expect(dd_eval(pred + " " + gt),
               "dd-eval: " + gt + "/CAM_C/frame0: missing (no .npy or .png ground truth for view CAM_C/frame0)");
        std::filesystem::remove(pred + "/CAM_C/frame0.npy");
    }
    // Size mismatch between prediction and ground truth.
    {
        std::vector<float> d(6, 1.0f);
        dd::write_npy_f32(gt + "/CAM_B/frame1.npy", d.data(), {2, 3});
        expect(dd_eval(pred + " " + gt), "dd-eval: " + gt + "/CAM_B/frame1.npy: ground truth is 3x2, the prediction " + pred +
                                             "/CAM_B/frame1.npy is 4x3 (width x height)");
        write_set(gt, 1.0f);
    }
    // Corrupt and invalid depth files.
    {
        std::ofstream(pred + "/CAM_A/frame1.npy") << "not numpy";
        expect(dd_eval(pred + " " + gt), "dd-eval: " + pred + "/CAM_A/frame1.npy: not a NumPy .npy file (bad magic)");
        std::vector<float> d(W * H, 1.0f);
        d[1] = -3;
        dd::write_npy_f32(pred + "/CAM_A/frame1.npy", d.data(), {H, W});
        expect(dd_eval(pred + " " + gt), "dd-eval: " + pred +
                                             "/CAM_A/frame1.npy: depth at row 0, column 1 is negative (expected a finite "
                                             "value >= 0, 0 = none)");
        write_set(pred, 1.0f);
    }
    // A sky mask of the wrong size.
    {
        std::vector<uint8_t> sky(2 * 2, 0);
        for (const char* v : kViews) dd::write_png_gray8(dir.file("sky") + "/" + v + ".png", sky.data(), 2, 2);
        expect(dd_eval(pred + " " + gt + " --sky " + dir.file("sky")),
               "dd-eval: " + dir.file("sky") + "/CAM_A/frame0.png: the sky mask is 2x2, the depth map is 4x3 (width x height)");
        std::filesystem::remove(dir.file("sky") + "/CAM_B/frame0.png");
        expect(dd_eval(pred + " " + gt + " --sky " + dir.file("sky")),
               "dd-eval: " + dir.file("sky") + "/CAM_B/frame0.png: missing (sky mask for view CAM_B/frame0)");
    }
    // Nothing half-written: a failed run leaves no JSON / CSV behind.
    {
        std::vector<float> d(W * H, 1.0f);
        dd::write_npy_f32(pred + "/CAM_C/frame0.npy", d.data(), {H, W});
        CHECK(dd_eval(pred + " " + gt + " --json " + dir.file("never.json") + " --csv " + dir.file("never.csv")).code == 2);
        CHECK(!std::filesystem::exists(dir.file("never.json")));
        CHECK(!std::filesystem::exists(dir.file("never.csv")));
    }
}
