#include "rig.h"

#include <cmath>

namespace synth {

const std::vector<CameraSpec>& camera_ring() {
    // nuScenes calibrated_sensor values, rounded (fx ≈ 1266 px, CAM_BACK ≈ 809 px at 1600 wide:
    // horizontal FOV ≈ 65° and ≈ 89°).
    static const std::vector<CameraSpec> ring = {
        {"CAM_FRONT_LEFT", {1.52, 0.49, 1.51}, 55.0, 1266.0 / 1600},
        {"CAM_FRONT", {1.70, 0.02, 1.51}, 0.0, 1266.0 / 1600},
        {"CAM_FRONT_RIGHT", {1.55, -0.49, 1.50}, -55.0, 1266.0 / 1600},
        {"CAM_BACK_RIGHT", {1.04, -0.48, 1.56}, -110.0, 1266.0 / 1600},
        {"CAM_BACK", {0.03, 0.00, 1.57}, 180.0, 809.0 / 1600},
        {"CAM_BACK_LEFT", {1.04, 0.48, 1.56}, 110.0, 1266.0 / 1600},
    };
    return ring;
}

std::array<double, 9> intrinsics(const CameraSpec& c, int width, int height) {
    const double f = c.fx_per_width * width;
    return {f, 0, width / 2.0, 0, f, height / 2.0, 0, 0, 1};
}

namespace {

// Columns are the frame's x, y, z axes expressed in the parent frame.
Pose from_axes(const Vec3& x, const Vec3& y, const Vec3& z, const Vec3& t) {
    return {x.x, y.x, z.x, t.x, x.y, y.y, z.y, t.y, x.z, y.z, z.z, t.z, 0, 0, 0, 1};
}

} // namespace

Pose camera_to_ego(const CameraSpec& c) {
    const double a = c.yaw_deg * M_PI / 180;
    const Vec3 forward{std::cos(a), std::sin(a), 0}, right{std::sin(a), -std::cos(a), 0}, down{0, 0, -1};
    return from_axes(right, down, forward, c.position);
}

Pose lidar_to_ego() { return from_axes({0, -1, 0}, {1, 0, 0}, {0, 0, 1}, {0.94, 0.0, 1.84}); }

Pose ego_to_world(int t, double step) { return from_axes({1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {t * step, -1.75, 0}); }

Pose compose(const Pose& a, const Pose& b) {
    Pose r{};
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j)
            for (int k = 0; k < 4; ++k) r[i * 4 + j] += a[i * 4 + k] * b[k * 4 + j];
    return r;
}

Vec3 rotate(const Pose& p, const Vec3& v) {
    return {p[0] * v.x + p[1] * v.y + p[2] * v.z, p[4] * v.x + p[5] * v.y + p[6] * v.z,
            p[8] * v.x + p[9] * v.y + p[10] * v.z};
}

Vec3 apply(const Pose& p, const Vec3& v) { return rotate(p, v) + Vec3{p[3], p[7], p[11]}; }

} // namespace synth
