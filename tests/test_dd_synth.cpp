// dd-synth: the clip loads, the ground truth is exact where it can be checked analytically,
// LiDAR projected with the pipeline's projection agrees with the ground truth within the range
// noise, and the same seed gives the same bytes.
#include <doctest/doctest.h>

#include "test_util.h"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/clip_json.h"
#include "pipeline/file_util.h"
#include "pipeline/geometry.h"
#include "pipeline/lidar_io.h"
#include "pipeline/preprocess.h"

namespace fs = std::filesystem;

namespace {

constexpr int kW = 320, kH = 180, kFrames = 2;

// One generated clip, shared by the test cases (generation is the slow part).
const std::string& clip_dir() {
    static const ddtest::TempDir dir("dd-synth-test");
    static const bool made = [] {
        const std::string& d = dir.path;
        REQUIRE(!d.empty());
        std::string out;
        const int rc = ddtest::run_command(ddtest::tool("dd-synth") + " --out " + d + " --width " + std::to_string(kW) + " --height " +
                               std::to_string(kH) + " --frames " + std::to_string(kFrames) + " --seed 7 --quiet",
                           &out);
        INFO(out);
        REQUIRE(rc == 0);
        return true;
    }();
    (void)made;
    return dir.path;
}

nlohmann::json clip_doc() { return nlohmann::json::parse(std::ifstream(clip_dir() + "/clip.json")); }

std::vector<float> gt_depth(const nlohmann::json& doc, int t, int v) {
    const std::string rel = doc["frames"][t]["views"][v]["_gt_depth"];
    const dd::DepthMap m = dd::read_depth_map(clip_dir() + "/" + rel, dd::DepthFormat::Npy, 1.0f);
    REQUIRE(m.width == kW);
    REQUIRE(m.height == kH);
    return m.depth;
}

double median(std::vector<double> v) {
    REQUIRE(!v.empty());
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
}

} // namespace

TEST_CASE("dd-synth: the clip loads as a nuScenes-like ring with LiDAR per frame") {
    const dd::RawClip clip = dd::load_clip_json(clip_dir() + "/clip.json");
    CHECK(clip.frames == kFrames);
    CHECK(clip.views == 6);
    const std::vector<std::string> ring = {"CAM_FRONT_LEFT", "CAM_FRONT", "CAM_FRONT_RIGHT",
                                           "CAM_BACK_RIGHT", "CAM_BACK",  "CAM_BACK_LEFT"};
    CHECK(clip.camera_names == ring);
    for (const dd::RawView& v : clip.images) {
        CHECK(v.width == kW);
        CHECK(v.height == kH);
        CHECK(v.name.rfind("CAM_", 0) == 0);
    }
    // Forward motion: the front camera moves 1 m along world x per frame.
    CHECK(clip.images[6 + 1].pose[3] - clip.images[1].pose[3] == doctest::Approx(1.0).epsilon(1e-6));
    REQUIRE(clip.lidar.size() == size_t(kFrames));
    for (const dd::RawLidar& l : clip.lidar) {
        CHECK(l.present);
        const size_t n = l.xyz.size() / 3;
        CHECK(n > 15000);     // most beams below the horizon return
        CHECK(n < 32 * 1084); // dropouts and sky beams
    }
    // The .pcd.bin columns: intensity in 0..255, ring an integer in 0..31.
    const std::vector<uint8_t> raw = dd::read_file_bytes(clip_dir() + "/lidar/0.pcd.bin");
    REQUIRE(raw.size() % 20 == 0);
    std::vector<float> f(raw.size() / 4);
    std::memcpy(f.data(), raw.data(), raw.size());
    int bad = 0;
    for (size_t i = 0; i < f.size(); i += 5)
        bad += !(f[i + 3] >= 0 && f[i + 3] <= 255) || !(f[i + 4] >= 0 && f[i + 4] <= 31 && f[i + 4] == std::floor(f[i + 4]));
    CHECK(bad == 0);
}

TEST_CASE("dd-synth: ground truth is finite, 0 only for sky, and exact on the open road") {
    const nlohmann::json doc = clip_doc();
    const dd::RawClip clip = dd::load_clip_json(clip_dir() + "/clip.json");
    for (int t = 0; t < kFrames; ++t)
        for (int v = 0; v < 6; ++v) {
            const std::vector<float> d = gt_depth(doc, t, v);
            const float cy = clip.images[size_t(t * 6 + v)].K[5];
            size_t sky = 0, bad = 0, below_horizon_sky = 0;
            for (int y = 0; y < kH; ++y)
                for (int x = 0; x < kW; ++x) {
                    const float z = d[size_t(y) * kW + x];
                    bad += !(std::isfinite(z) && z >= 0 && z < 500);
                    sky += z == 0;
                    // The block is closed: every ray that points downwards meets a surface.
                    below_horizon_sky += z == 0 && y + 0.5f > cy;
                }
            INFO("frame " << t << " view " << v);
            CHECK(bad == 0);
            CHECK(below_horizon_sky == 0);
            CHECK(sky < size_t(kW * kH) / 2);
            // Looking along the street the level cameras see sky (sideways, facades may fill the view).
            if (v == 1 || v == 4) CHECK(sky > 0);
        }
    // CAM_FRONT looks down the clear ego lane: its bottom-centre pixel sees the road, at camera
    // z = h · fy / (v + ½ − cy) for a level camera at height h.
    const dd::RawView& front = clip.images[1];
    const double h = front.pose[11], fy = front.K[4], cy = front.K[5];
    const std::vector<float> d = gt_depth(doc, 0, 1);
    CHECK(d[size_t(kH - 1) * kW + kW / 2] == doctest::Approx(h * fy / (kH - 0.5 - cy)).epsilon(1e-5));
}

TEST_CASE("dd-synth: LiDAR projected by the pipeline agrees with the ground truth") {
    const nlohmann::json doc = clip_doc();
    const dd::RawClip clip = dd::load_clip_json(clip_dir() + "/clip.json");
    std::vector<double> all, flat;
    size_t in_sky = 0;
    for (int t = 0; t < kFrames; ++t)
        for (int v = 0; v < 6; ++v) {
            const dd::RawView& rv = clip.images[size_t(t * 6 + v)];
            const dd::RawLidar& l = clip.lidar[size_t(t)];
            const dd::Mat4d T = dd::mul(dd::to_double(dd::world_to_camera(rv.pose, rv.convention)),
                                        dd::to_double(l.sensor_to_world));
            std::vector<float> sparse(size_t(kW) * kH, 0.0f);
            dd::project_points(l.xyz.data(), l.xyz.size() / 3, T, rv.K, kW, kH, 0.1f, 1000.0f, sparse.data());
            const std::vector<float> d = gt_depth(doc, t, v);
            for (int y = 1; y < kH - 1; ++y)
                for (int x = 1; x < kW - 1; ++x) {
                    const size_t i = size_t(y) * kW + x;
                    if (sparse[i] == 0) continue;
                    if (d[i] == 0) {
                        ++in_sky;  // a spurious return, or an edge pixel whose centre sees sky
                        continue;
                    }
                    const double delta = std::fabs(double(sparse[i]) - d[i]);
                    all.push_back(delta);
                    // Where the surface is locally flat in depth, the point's position inside
                    // the pixel hardly matters: the difference is the range noise alone.
                    const float n4[] = {d[i - 1], d[i + 1], d[i - size_t(kW)], d[i + size_t(kW)]};
                    bool smooth = true;
                    for (float z : n4) smooth &= std::fabs(z - d[i]) < 0.02f;
                    if (smooth) flat.push_back(delta);
                }
        }
    MESSAGE("points: " << all.size() << " (" << flat.size() << " on flat pixels), in sky: " << in_sky
                       << ", median |dz| all " << median(all) << " m, flat " << median(flat) << " m");
    CHECK(all.size() > 2000);
    CHECK(flat.size() > 500);
    CHECK(median(all) < 0.05);   // every point that hit a surface, edges and oblique surfaces included
    // σ = 2 cm range noise: the median |dz| of a Gaussian is 0.674 σ ≈ 1.35 cm.
    CHECK(median(flat) < 0.02);
    CHECK(median(flat) > 0.008);
}

TEST_CASE("dd-synth: the same seed gives the same bytes, another seed another street") {
    const ddtest::TempDir again_dir("dd-synth-test"), other_dir("dd-synth-test");
    REQUIRE((!again_dir.path.empty() && !other_dir.path.empty()));
    const std::string &again = again_dir.path, &other = other_dir.path;
    std::string out;
    const std::string args = " --width " + std::to_string(kW) + " --height " + std::to_string(kH) + " --frames " +
                             std::to_string(kFrames) + " --quiet";
    REQUIRE(ddtest::run_command(ddtest::tool("dd-synth") + " --out " + again + args + " --seed 7", &out) == 0);
    REQUIRE(ddtest::run_command(ddtest::tool("dd-synth") + " --out " + other + args + " --seed 8", &out) == 0);
    size_t files = 0, differ = 0;
    for (const auto& e : fs::recursive_directory_iterator(clip_dir())) {
        if (!e.is_regular_file()) continue;
        const std::string rel = fs::relative(e.path(), clip_dir()).string();
        INFO(rel);
        CHECK(dd::read_file_bytes(e.path().string()) == dd::read_file_bytes(again + "/" + rel));
        if (fs::exists(other + "/" + rel) && dd::read_file_bytes(e.path().string()) != dd::read_file_bytes(other + "/" + rel))
            ++differ;
        ++files;
    }
    CHECK(files == 1 + size_t(kFrames) * (6 * 2 + 1));  // clip.json, PNG + GT per view, LiDAR per frame
    CHECK(differ == files);
    fs::remove_all(again);
    fs::remove_all(other);
}

TEST_CASE("dd-synth: bad arguments are exit code 2 with a message") {
    std::string out;
    CHECK(ddtest::run_command(ddtest::tool("dd-synth") + " --width 3", &out) == 2);
    CHECK(out.find("--width") != std::string::npos);
    CHECK(ddtest::run_command(ddtest::tool("dd-synth") + " --gt-size 70", &out) == 2);
    CHECK(out.find("WxH") != std::string::npos);
    CHECK(ddtest::run_command(ddtest::tool("dd-synth") + " --bogus", &out) == 2);
}
