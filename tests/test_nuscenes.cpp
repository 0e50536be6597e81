// dd-nuscenes on a small nuScenes-format table set written here: 3 scenes (5 samples → 2 clips,
// 3 samples → too short, 4 samples with a missing camera → incomplete), tiny JPEGs and .pcd.bin
// files. Checks the clips, frames, poses (pipeline.md §4.1), LiDAR transforms (§5.2: no ego motion)
// and paths, and that load_clip_json + preprocess_clip read them back.
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "image_test_util.h"
#include "pipeline/clip_json.h"
#include "pipeline/preprocess.h"
#include "tensor/error.h"

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const std::vector<std::string> kCams = {"CAM_FRONT_LEFT", "CAM_FRONT", "CAM_FRONT_RIGHT",
                                        "CAM_BACK_RIGHT", "CAM_BACK", "CAM_BACK_LEFT"};

std::string bin_dir() {
    const char* d = std::getenv("DD_BIN_DIR");
    return d ? d : "build/bin";
}

struct Run {
    int rc;
    std::string out;
};

Run run(const std::string& args, const std::string& log) {
    const int st = std::system((bin_dir() + "/dd-nuscenes " + args + " > " + log + " 2>&1").c_str());
    const std::vector<uint8_t> b = ddtest::read_bytes(log);
    return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, std::string(b.begin(), b.end())};
}

// Row-major 4x4 from translation + quaternion (w, x, y, z), written out independently of ddcore.
std::array<double, 16> rt(const std::vector<double>& t, const std::vector<double>& q) {
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    return {w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y), t[0],
            2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x), t[1],
            2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z, t[2],
            0, 0, 0, 1};
}
std::array<double, 16> mul(const std::array<double, 16>& a, const std::array<double, 16>& b) {
    std::array<double, 16> r{};
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j)
            for (int k = 0; k < 4; ++k) r[i * 4 + j] += a[i * 4 + k] * b[k * 4 + j];
    return r;
}
double max_diff(const json& m, const std::array<double, 16>& e) {
    double d = 0;
    for (int i = 0; i < 16; ++i) d = std::fmax(d, std::fabs(m[i / 4][i % 4].get<double>() - e[i]));
    return d;
}

// A yaw rotation (about z) by a radians as a quaternion.
std::vector<double> yaw(double a) { return {std::cos(a / 2), 0, 0, std::sin(a / 2)}; }
// Camera → ego for a camera looking along ego yaw a: yaw(a) ⊗ (0.5, −0.5, 0.5, −0.5) (front camera).
std::vector<double> cam_rot(double a) {
    const std::vector<double> p = yaw(a), q = {0.5, -0.5, 0.5, -0.5};
    return {p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3], p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2],
            p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1], p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0]};
}

struct Dataset {
    ddtest::TempDir tmp{"dd-nusc"};
    std::string root;
    json scene = json::array(), sample = json::array(), sample_data = json::array(), calib = json::array(),
         ego = json::array(), sensor = json::array();
    std::map<std::string, std::array<double, 16>> ego_of_sd, calib_of_channel;
    std::vector<std::vector<std::string>> scene_samples;
    int sd_count = 0, ego_count = 0;

    Dataset() {
        root = tmp / "nuscenes";
        // Sensors and their calibration: LiDAR 1.75 m up; cameras 1.5 m up, on a ring.
        auto add_sensor = [&](const std::string& ch, const std::vector<double>& t, const std::vector<double>& q, bool cam) {
            sensor.push_back({{"token", "sensor_" + ch}, {"channel", ch}, {"modality", cam ? "camera" : "lidar"}});
            json c = {{"token", "calib_" + ch}, {"sensor_token", "sensor_" + ch}, {"translation", t}, {"rotation", q}};
            c["camera_intrinsic"] = cam ? json::array({{20.0, 0.0, 8.0}, {0.0, 20.0, 4.5}, {0.0, 0.0, 1.0}}) : json::array();
            calib.push_back(c);
            calib_of_channel[ch] = rt(t, q);
        };
        add_sensor("LIDAR_TOP", {0, 0, 1.75}, {1, 0, 0, 0}, false);
        for (size_t v = 0; v < kCams.size(); ++v) {
            const double a = v == 1 ? 0.0 : (double(v) - 1.0) * -1.0;  // CAM_FRONT exactly forward
            add_sensor(kCams[v], {v == 1 ? 1.5 : 1.0 + 0.1 * double(v), v == 1 ? 0.0 : 0.2 * double(v), 1.5}, cam_rot(a), true);
        }
        add_scene("scene-0001", 5, "");
        add_scene("scene-0002", 3, "");
        add_scene("scene-0003", 4, "CAM_BACK");
        const std::string tv = root + "/v1.0-mini/";
        ddtest::write_text(tv + "scene.json", scene.dump());
        ddtest::write_text(tv + "sample.json", sample.dump());
        ddtest::write_text(tv + "sample_data.json", sample_data.dump());
        ddtest::write_text(tv + "calibrated_sensor.json", calib.dump());
        ddtest::write_text(tv + "ego_pose.json", ego.dump());
        ddtest::write_text(tv + "sensor.json", sensor.dump());
    }

    // One ego pose per sample_data (each sensor has its own timestamp).
    std::string add_ego(double x, double a) {
        const std::string tok = "ego_" + std::to_string(ego_count++);
        ego.push_back({{"token", tok}, {"timestamp", 0}, {"translation", {x, 0.5 * x, 0.1}}, {"rotation", yaw(a)}});
        return tok;
    }

    void add_sd(const std::string& sample_tok, const std::string& ch, bool key, double x, double a) {
        const std::string tok = "sd_" + std::to_string(sd_count++);
        const bool cam = ch != "LIDAR_TOP";
        const std::string file = "samples/" + ch + "/" + sample_tok + "__" + ch + (key ? "" : "_sweep") + (cam ? ".jpg" : ".pcd.bin");
        if (cam) {
            std::vector<unsigned char> rgb(16 * 9 * 3, (unsigned char)(sd_count * 3));
            ddtest::write_jpg_rgb(root + "/" + file, 16, 9, rgb.data());
        } else {
            // One point 10 m ahead at the front camera's height, in the LiDAR frame.
            const float pts[2][5] = {{10.0f, 0.0f, -0.25f, 5.0f, 1.0f}, {-3.0f, 0.0f, 0.0f, 1.0f, 2.0f}};
            ddtest::write_bytes(root + "/" + file, pts, sizeof pts);
        }
        const std::string e = add_ego(x, a);
        ego_of_sd[tok] = rt({x, 0.5 * x, 0.1}, yaw(a));
        sample_data.push_back({{"token", tok}, {"sample_token", sample_tok}, {"ego_pose_token", e},
                               {"calibrated_sensor_token", "calib_" + ch}, {"timestamp", 0}, {"fileformat", cam ? "jpg" : "pcd"},
                               {"is_key_frame", key}, {"height", cam ? 9 : 0}, {"width", cam ? 16 : 0}, {"filename", file},
                               {"prev", ""}, {"next", ""}});
    }

    void add_scene(const std::string& name, int n, const std::string& drop_channel) {
        std::vector<std::string> toks;
        for (int i = 0; i < n; ++i) toks.push_back(name + "_s" + std::to_string(i));
        scene_samples.push_back(toks);
        scene.push_back({{"token", name + "_tok"}, {"log_token", "log"}, {"nbr_samples", n}, {"first_sample_token", toks[0]},
                         {"last_sample_token", toks.back()}, {"name", name}, {"description", ""}});
        for (int i = 0; i < n; ++i) {
            sample.push_back({{"token", toks[i]}, {"timestamp", i}, {"scene_token", name + "_tok"},
                              {"prev", i ? toks[i - 1] : ""}, {"next", i + 1 < n ? toks[i + 1] : ""}});
            add_sd(toks[i], "LIDAR_TOP", true, 2.0 * i, 0.1 * i);
            add_sd(toks[i], "LIDAR_TOP", false, 2.0 * i + 0.5, 0.1 * i);  // a sweep: never used
            for (size_t v = 0; v < kCams.size(); ++v) {
                if (kCams[v] == drop_channel && i == 2) continue;
                add_sd(toks[i], kCams[v], true, 2.0 * i + 0.05 * double(v + 1), 0.1 * i + 0.01 * double(v));
            }
        }
    }
};

} // namespace

TEST_CASE("dd-nuscenes: clips, frames, poses and paths from nuScenes tables") {
    Dataset ds;
    const std::string out = ds.tmp / "clips";
    const Run r = run(ds.root + " --version v1.0-mini --out " + out, ds.tmp / "log.txt");
    INFO(r.out);
    REQUIRE(r.rc == 0);
    CHECK(r.out.find("wrote 2 clip(s)") != std::string::npos);
    CHECK(r.out.find("skipped 1 short scene(s), 1 incomplete clip(s)") != std::string::npos);
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(out)) files.push_back(e.path().filename().string());
    std::sort(files.begin(), files.end());
    CHECK(files == std::vector<std::string>{"scene-0001_000.json", "scene-0001_001.json"});

    for (int start = 0; start < 2; ++start) {
        CAPTURE(start);
        const std::string path = out + "/scene-0001_00" + std::to_string(start) + ".json";
        const std::vector<uint8_t> b = ddtest::read_bytes(path);
        const json clip = json::parse(b.begin(), b.end());
        CHECK(clip["version"] == 1);
        CHECK(clip["cameras"] == json(kCams));
        CHECK(clip["convention"] == "cam_to_world");
        REQUIRE(clip["frames"].size() == 4);
        for (int t = 0; t < 4; ++t) {
            const json& fr = clip["frames"][t];
            const std::string st = ds.scene_samples[0][size_t(start + t)];
            CHECK(fr["_sample_token"] == st);
            for (size_t v = 0; v < kCams.size(); ++v) {
                const json& vw = fr["views"][v];
                const std::string file = "samples/" + kCams[v] + "/" + st + "__" + kCams[v] + ".jpg";
                CHECK(vw["image"] == "../nuscenes/" + file);
                CHECK(vw["name"] == "samples/" + kCams[v] + "/" + st + "__" + kCams[v]);
                const std::string sd = vw["_sample_data_token"];
                // §4.1: c2w = ego→global of the camera's own sample_data · cam→ego.
                CHECK(max_diff(vw["pose"], mul(ds.ego_of_sd[sd], ds.calib_of_channel[kCams[v]])) < 1e-12);
                CHECK(vw["K"][0][2] == 8.0);
            }
            const json& li = fr["lidar"];
            CHECK(li["points"] == "../nuscenes/samples/LIDAR_TOP/" + st + "__LIDAR_TOP.pcd.bin");
            CHECK(li["format"] == "nuscenes_pcd_bin");
            REQUIRE(li["sensor_to_camera"].size() == 6);
        }
    }

    // Read back and preprocess: the LiDAR point 10 m ahead of the LiDAR lands at the front
    // camera's principal point with z = 8.5, whatever the ego poses (no ego motion, §5.2).
    const dd::RawClip raw = dd::load_clip_json(out + "/scene-0001_001.json");
    CHECK(raw.frames == 4);
    CHECK(raw.views == 6);
    CHECK(raw.images[0].width == 16);
    CHECK(raw.images[0].height == 9);
    CHECK(raw.images[7].name == "samples/CAM_FRONT/scene-0001_s2__CAM_FRONT");
    REQUIRE(raw.lidar.size() == 4);
    CHECK(raw.lidar[0].xyz == std::vector<float>{10, 0, -0.25f, -3, 0, 0});
    const dd::ClipData d = dd::preprocess_clip(raw, 16, 9, {0.485f, 0.456f, 0.406f}, {0.229f, 0.224f, 0.225f}, 0.1f, 80.f);
    for (int t = 0; t < 4; ++t) CHECK(d.sparse_depth[(size_t(t) * 6 + 1) * 16 * 9 + 4 * 16 + 8] == 8.5f);
}

TEST_CASE("dd-nuscenes: --scene and bad input") {
    Dataset ds;
    const std::string out = ds.tmp / "clips";
    Run r = run(ds.root + " --scene scene-0002 --out " + out, ds.tmp / "log.txt");
    CHECK(r.rc == 0);
    CHECK(r.out.find("wrote 0 clip(s)") != std::string::npos);
    r = run(ds.root + " --scene scene-0001 --out " + out, ds.tmp / "log.txt");
    CHECK(r.rc == 0);
    CHECK(r.out.find("wrote 2 clip(s)") != std::string::npos);
    r = run(ds.root + " --scene scene-9 --out " + out, ds.tmp / "log.txt");
    CHECK(r.rc == 2);
    CHECK(r.out == "dd-nuscenes: " + ds.root + "/v1.0-mini/scene.json: no scene named \"scene-9\" (scenes: scene-0001, "
                                               "scene-0002, scene-0003)\n");
    r = run(ds.root + " --version v1.0-trainval --out " + out, ds.tmp / "log.txt");
    CHECK(r.rc == 2);
    CHECK(r.out == "dd-nuscenes: " + ds.root + "/v1.0-trainval: no such directory (DATAROOT must contain the table "
                                               "folder of --version v1.0-trainval)\n");
    fs::remove(ds.root + "/v1.0-mini/ego_pose.json");
    r = run(ds.root + " --out " + out, ds.tmp / "log.txt");
    CHECK(r.rc == 2);
    CHECK(r.out == "dd-nuscenes: cannot open \"" + ds.root + "/v1.0-mini/ego_pose.json\": No such file or directory\n");
    r = run(ds.root, ds.tmp / "log.txt");
    CHECK(r.rc == 2);
}
