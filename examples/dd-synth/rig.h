// The sensor rig, modelled on nuScenes: six cameras in ring order (FRONT_LEFT, FRONT, FRONT_RIGHT,
// BACK_RIGHT, BACK, BACK_LEFT) with nuScenes' mounting positions, yaws and focal lengths (scaled
// from 1600×900), a roof LiDAR (LIDAR_TOP axes: x right, y forward, z up), and an ego vehicle
// driving +x in the right-hand lane. Ego frame: x forward, y left, z up; cameras: OpenCV axes.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "vec.h"

namespace synth {

using Pose = std::array<double, 16>;  // 4×4 row-major rigid transform

struct CameraSpec {
    std::string name;
    Vec3 position;      // in the ego frame, metres
    double yaw_deg;     // about ego z, counter-clockwise from forward
    double fx_per_width;  // nuScenes fx / 1600
};

const std::vector<CameraSpec>& camera_ring();

// Square pixels, principal point at the image centre.
std::array<double, 9> intrinsics(const CameraSpec& c, int width, int height);

Pose camera_to_ego(const CameraSpec& c);
Pose lidar_to_ego();
// The ego at frame t: x = t · step, in the lane centre y = −1.75, heading +x.
Pose ego_to_world(int t, double step);

Pose compose(const Pose& a, const Pose& b);  // a · b
Vec3 apply(const Pose& p, const Vec3& v);     // rotation and translation
Vec3 rotate(const Pose& p, const Vec3& v);    // rotation only

} // namespace synth
