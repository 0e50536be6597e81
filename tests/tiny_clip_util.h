// The drivingdepth-tiny fixture's inputs written out as a clip.json (2 frames x 6 views of
// 70x42 PNGs, world-to-camera poses, per-view LiDAR depth maps as .npy): the clip the
// end-to-end tool tests (dd-run, dd-quant-eval) feed their tools.
#pragma once
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/image_write.h"
#include "pipeline/npy.h"
#include "tensor/safetensors.h"
#include "test_util.h"

namespace ddtest {

// Writes dir/clip.json and its files; returns the clip.json document.
inline nlohmann::json write_tiny_clip(const std::string& dir) {
    using nlohmann::json;
    auto in = dd::SafetensorsFile::open(data_dir() + "/drivingdepth-tiny/inputs.safetensors");
    const auto img = in->to_floats("image_u8"), K = in->to_floats("intrinsics");
    const auto w2c = in->to_floats("origin_extrinsics_w2c"), lidar = in->to_floats("sparse_depth");
    const int H = 42, W = 70;
    const char* cams[] = {"CAM_FRONT_LEFT", "CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_BACK_RIGHT", "CAM_BACK", "CAM_BACK_LEFT"};
    json frames = json::array();
    for (int t = 0; t < 2; ++t) {
        json views = json::array();
        for (int v = 0; v < 6; ++v) {
            const int s = t * 6 + v;
            std::vector<uint8_t> rgb(size_t(H * W * 3));
            for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = uint8_t(img[size_t(s) * rgb.size() + i]);
            const std::string name = std::string(cams[v]) + "_" + std::to_string(t);
            dd::write_png_rgb8(dir + "/" + name + ".png", rgb.data(), W, H);
            dd::write_npy_f32(dir + "/" + name + ".npy", &lidar[size_t(s) * H * W], {H, W});
            json k = json::array(), pose = json::array();
            for (int r = 0; r < 3; ++r) k.push_back({K[size_t(s) * 9 + r * 3], K[size_t(s) * 9 + r * 3 + 1], K[size_t(s) * 9 + r * 3 + 2]});
            for (int r = 0; r < 4; ++r) {
                json row = json::array();
                for (int c = 0; c < 4; ++c) row.push_back(r == 3 ? (c == 3 ? 1.0 : 0.0) : w2c[size_t(s) * 16 + r * 4 + c]);
                pose.push_back(row);
            }
            views.push_back({{"image", name + ".png"}, {"K", k}, {"pose", pose}, {"convention", "world_to_cam"},
                             {"sparse_depth", {{"path", name + ".npy"}, {"format", "npy"}}}});
        }
        frames.push_back({{"views", views}});
    }
    json clip = {{"version", 1}, {"cameras", std::vector<std::string>(cams, cams + 6)}, {"frames", frames}};
    std::ofstream(dir + "/clip.json") << clip.dump(1);
    return clip;
}

} // namespace ddtest
