// dd-synth: a synthetic driving clip with exact ground truth, for the demo (`make run`), tests
// and dd-eval. A procedural street (scene.h) is ray-cast for a nuScenes-like six-camera ring
// (rig.h) over a few frames of forward motion, with a simulated 32-beam LiDAR (lidar.h).
// Writes into --out:
//   clip.json                      the clip (docs/clip-json.md), poses cam_to_world
//   CAM_<name>/<t>.png             images (so dd-run names its outputs CAM_<name>/<t>)
//   gt_depth/CAM_<name>/<t>.npy    float32 (H, W) camera-z depth in metres, 0 = sky
//   gt_depth_<W>x<H>/…             the same rendered at another size (--gt-size, e.g. the model's)
//   lidar/<t>.pcd.bin              nuScenes float32 × 5 (x, y, z, intensity, ring), sensor frame
// The same arguments give the same bytes (hash-based randomness, per-pixel independent work).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "cli_args.h"
#include "lidar.h"
#include "pipeline/atomic_file.h"
#include "pipeline/image_write.h"
#include "pipeline/npy.h"
#include "render.h"
#include "scene.h"
#include "tensor/error.h"

namespace {

struct Options {
    std::string out = "synth-clip";
    int frames = 4, width = 448, height = 252, gt_width = 0, gt_height = 0;
    uint64_t seed = 0;
    double step = 1.0;
    bool quiet = false;
};

void usage(FILE* f) {
    std::fputs(
        "usage: dd-synth [--out DIR] [--frames N] [--width W] [--height H] [--seed S] [--step M]\n"
        "                [--gt-size WxH] [--quiet]\n"
        "A synthetic nuScenes-like clip (6 cameras, 32-beam LiDAR) with exact ground-truth depth.\n"
        "  --out DIR      output folder (default synth-clip); DIR/clip.json is the clip\n"
        "  --frames N     frames of forward motion (default 4)\n"
        "  --width W, --height H   image size (default 448x252; K scales with the width)\n"
        "  --seed S       scene layout and sensor noise (default 0); same seed, same bytes\n"
        "  --step M       metres driven per frame (default 1)\n"
        "  --gt-size WxH  also write ground truth rendered at WxH (e.g. the model's input size,\n"
        "                 to score dd-run's outputs with dd-eval) into gt_depth_WxH/\n"
        "Ground truth: float32 .npy, camera z in metres, 0 where a pixel sees sky.\n",
        f);
}

// Entries rounded to float32 (what the pipeline reads) with round-off zeros snapped to 0, so
// the renderer uses exactly the numbers clip.json holds.
template <size_t N> std::array<double, N> as_written(std::array<double, N> m) {
    for (double& v : m) v = std::fabs(v) < 1e-9 ? 0.0 : double(float(v));
    return m;
}

// The shortest decimal that reads back as the same float32 (0.94, not 0.9399999976158142).
double shortest(double v) {
    char buf[32];
    for (int digits = 6; digits < 9; ++digits) {
        std::snprintf(buf, sizeof buf, "%.*g", digits, v);
        if (std::strtof(buf, nullptr) == float(v)) return std::strtod(buf, nullptr);
    }
    return double(float(v));
}

template <size_t N> nlohmann::json rows(const std::array<double, N>& m, int cols) {
    nlohmann::json j = nlohmann::json::array();
    for (size_t r = 0; r < N / size_t(cols); ++r) {
        nlohmann::json row = nlohmann::json::array();
        for (int c = 0; c < cols; ++c) row.push_back(shortest(m[r * size_t(cols) + size_t(c)]));
        j.push_back(row);
    }
    return j;
}

// Indented JSON with arrays of plain numbers on one line, so matrices read as rows.
std::string pretty(const nlohmann::json& j) {
    const std::string in = j.dump(1);
    std::string out;
    for (size_t i = 0; i < in.size(); ++i) {
        if (in[i] == '[') {
            const size_t end = in.find_first_of("[]{\"", i + 1);
            if (end != std::string::npos && in[end] == ']') {
                out += '[';
                for (size_t k = i + 1; k < end; ++k)
                    if (in[k] != '\n' && !(in[k] == ' ' && (out.back() == '[' || out.back() == ' '))) out += in[k];
                while (out.back() == ' ') out.pop_back();
                out += ']';
                i = end;
                continue;
            }
        }
        out += in[i];
    }
    return out + "\n";
}

bool parse_size(const std::string& s, int* w, int* h) {
    return std::sscanf(s.c_str(), "%dx%d", w, h) == 2 && *w >= 8 && *h >= 8 && *w <= 8192 && *h <= 8192;
}

int run(const Options& o) {
    using namespace synth;
    namespace fs = std::filesystem;
    const auto t0 = std::chrono::steady_clock::now();
    const Scene scene = make_scene(o.seed, (o.frames - 1) * o.step);
    const auto& ring = camera_ring();
    const bool extra_gt = o.gt_width > 0;
    const std::string gt_extra_dir = "gt_depth_" + std::to_string(o.gt_width) + "x" + std::to_string(o.gt_height);
    fs::create_directories(o.out + "/lidar");
    for (const CameraSpec& c : ring) {
        fs::create_directories(o.out + "/" + c.name);
        fs::create_directories(o.out + "/gt_depth/" + c.name);
        if (extra_gt) fs::create_directories(o.out + "/" + gt_extra_dir + "/" + c.name);
    }

    nlohmann::json frames = nlohmann::json::array();
    size_t points = 0;
    for (int t = 0; t < o.frames; ++t) {
        const Pose ego = ego_to_world(t, o.step);
        nlohmann::json views = nlohmann::json::array();
        for (const CameraSpec& c : ring) {
            const std::string stem = c.name + "/" + std::to_string(t);
            const auto K = as_written(intrinsics(c, o.width, o.height));
            const Pose pose = as_written(compose(ego, camera_to_ego(c)));
            const View v = render_view(scene, K, pose, o.width, o.height);
            dd::write_png_rgb8(o.out + "/" + stem + ".png", v.rgb.data(), o.width, o.height);
            dd::write_npy_f32(o.out + "/gt_depth/" + stem + ".npy", v.depth.data(), {o.height, o.width});
            nlohmann::json view = {{"image", stem + ".png"}, {"K", rows(K, 3)}, {"pose", rows(pose, 4)},
                                   {"_gt_depth", "gt_depth/" + stem + ".npy"}};
            if (extra_gt) {
                // K scaled as the pipeline scales it (per axis, no half-pixel shift).
                std::array<double, 9> Ks = K;
                Ks[0] *= double(o.gt_width) / o.width, Ks[2] *= double(o.gt_width) / o.width;
                Ks[4] *= double(o.gt_height) / o.height, Ks[5] *= double(o.gt_height) / o.height;
                const View g = render_view(scene, Ks, pose, o.gt_width, o.gt_height, false);
                dd::write_npy_f32(o.out + "/" + gt_extra_dir + "/" + stem + ".npy", g.depth.data(), {o.gt_height, o.gt_width});
            }
            views.push_back(view);
        }
        const Pose s2w = as_written(compose(ego, lidar_to_ego()));
        const std::vector<float> cloud = scan(scene, s2w, LidarParams{}, o.seed, t);
        points += cloud.size() / 5;
        const std::string lidar = "lidar/" + std::to_string(t) + ".pcd.bin";
        write_pcd_bin(o.out + "/" + lidar, cloud);
        frames.push_back({{"views", views},
                          {"lidar", {{"points", lidar}, {"format", "nuscenes_pcd_bin"}, {"sensor_to_world", rows(s2w, 4)}}},
                          {"_ego_to_world", rows(as_written(ego), 4)}});
    }
    nlohmann::json cams = nlohmann::json::array();
    for (const CameraSpec& c : ring) cams.push_back(c.name);
    const nlohmann::json clip = {
        {"version", 1},
        {"_synthetic", {{"generator", "dd-synth"}, {"seed", o.seed}, {"frames", o.frames}, {"width", o.width},
                        {"height", o.height}, {"step_m", o.step},
                        {"gt_depth", "float32 .npy (H, W): camera-z depth in metres of the surface at each pixel "
                                     "centre; 0 = sky"},
                        {"lidar", "32 beams, -30.67..+10.67 deg, 1084 azimuths, 100 m, range noise 2 cm, dropouts, "
                                  "spurious early returns; LIDAR_TOP axes (x right, y forward, z up)"}}},
        {"cameras", cams},
        {"convention", "cam_to_world"},
        {"frames", frames}};
    const std::string text = pretty(clip);
    dd::write_file_atomic(o.out + "/clip.json", text.data(), text.size());  // last: the build's stamp
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!o.quiet)
        std::printf("dd-synth: %d frames x %zu views at %dx%d, %zu LiDAR points -> %s/clip.json (%.2f s)\n", o.frames,
                    ring.size(), o.width, o.height, points, o.out.c_str(), secs);
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    Options o;
    dd::cli::Args args("dd-synth", argc, argv);
    while (args.next()) {
        const std::string& a = args.arg();
        if (a == "--help" || a == "-h") { usage(stdout); return 0; }
        else if (a == "--out") o.out = args.value();
        else if (a == "--frames") o.frames = int(args.integer(1, 1000));
        else if (a == "--width") o.width = int(args.integer(8, 8192));
        else if (a == "--height") o.height = int(args.integer(8, 8192));
        else if (a == "--seed") o.seed = args.unsigned64();
        else if (a == "--step") {
            o.step = args.number();
            if (!(o.step >= 0 && o.step <= 20)) args.fail("--step must be in [0, 20] metres");
        }
        else if (a == "--quiet") o.quiet = true;
        else if (a == "--gt-size") {
            const std::string v = args.value();
            if (!parse_size(v, &o.gt_width, &o.gt_height)) args.fail("--gt-size expects WxH (8..8192 each), got '" + v + "'");
        } else {
            std::fprintf(stderr, "dd-synth: unknown argument '%s'\n", a.c_str());
            usage(stderr);
            return 2;
        }
    }
    if ((o.frames - 1) * o.step > 100) {
        std::fprintf(stderr, "dd-synth: the drive (frames - 1) x step must stay within the 100 m street\n");
        return 2;
    }
    try {
        return run(o);
    } catch (const dd::Error& e) {
        std::fprintf(stderr, "dd-synth: %s\n", e.what());
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "dd-synth: %s\n", e.what());
        return 1;
    }
}
