#include "raw_clip_bridge.h"

#include <cstring>
#include <random>

CClip to_c_clip(const dd::RawClip& raw) {
    CClip c;
    c.views.resize(raw.images.size());
    for (size_t i = 0; i < raw.images.size(); ++i) {
        const dd::RawView& r = raw.images[i];
        dd_view& v = c.views[i];
        std::memset(&v, 0, sizeof v);
        v.pixels = r.rgb.data();
        v.width = r.width;
        v.height = r.height;
        v.format = DD_PIXEL_RGB8;
        std::memcpy(v.K, r.K.data(), sizeof v.K);
        std::memcpy(v.pose, r.pose.data(), sizeof v.pose);
        v.convention = r.convention == dd::PoseConvention::CamToWorld ? DD_POSE_CAM_TO_WORLD : DD_POSE_WORLD_TO_CAM;
        v.sparse_depth = r.sparse_depth.empty() ? nullptr : r.sparse_depth.data();
    }
    bool any_cloud = false;
    for (const dd::RawLidar& l : raw.lidar) any_cloud = any_cloud || l.present;
    if (any_cloud) {
        c.lidar.resize(raw.lidar.size());
        for (size_t t = 0; t < raw.lidar.size(); ++t) {
            dd_lidar& l = c.lidar[t];
            std::memset(&l, 0, sizeof l);
            l.points = raw.lidar[t].xyz.data();
            l.n_points = raw.lidar[t].xyz.size() / 3;
            l.stride = 3;
            std::memcpy(l.sensor_to_world, raw.lidar[t].sensor_to_world.data(), sizeof l.sensor_to_world);
        }
    }
    c.clip = dd_clip_init();
    c.clip.frames = raw.frames;
    c.clip.views = raw.views;
    c.clip.images = c.views.data();
    c.clip.lidar = c.lidar.empty() ? nullptr : c.lidar.data();
    return c;
}

void keep_lidar_fraction(dd::RawClip& raw, double fraction, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (dd::RawLidar& l : raw.lidar) {
        std::vector<float> kept;
        for (size_t p = 0; p + 2 < l.xyz.size(); p += 3)
            if (u(rng) < fraction) kept.insert(kept.end(), l.xyz.begin() + long(p), l.xyz.begin() + long(p) + 3);
        l.xyz = std::move(kept);
    }
    for (dd::RawView& v : raw.images)
        for (float& d : v.sparse_depth)
            if (d > 0 && u(rng) >= fraction) d = 0;
}
