// Per-clip point clouds as binary little-endian PLY (x, y, z float32; red, green, blue uint8),
// in world coordinates, written atomically.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace dd {

// One view to unproject: pixel (u, v) with depth z > 0 (camera-frame z, not range) becomes
// X_cam = z·K⁻¹·(u + 0.5, v + 0.5, 1) — the pixel centre, consistent with LiDAR projection
// truncating to the pixel index (pipeline.md §5) — and X_world = inverse(w2c)·X_cam.
struct CloudView {
    int width = 0, height = 0;
    const float* depth = nullptr;       // height·width metres
    const uint8_t* rgb = nullptr;       // height·width·3, or null: coloured by depth (see below)
    const uint8_t* sky_mask = nullptr;  // nonzero = skipped; may be null
    std::array<float, 9> K{};           // intrinsics at width x height, row-major
    std::array<float, 16> w2c{};        // absolute world→camera, row-major
    int stride = 1;                     // keep every stride-th row and column (1 = every pixel)
};

// All views into one PLY; skips sky, non-finite and z ≤ 0 pixels. Returns the points written.
size_t write_depth_point_cloud_ply(const std::string& path, const std::vector<CloudView>& views);

// One LiDAR sweep: points in the sensor frame and the sensor→world pose.
struct LidarSweep {
    const float* xyz = nullptr;  // 3·n
    size_t n = 0;
    std::array<float, 16> sensor_to_world{};  // row-major
};

// All sweeps into one PLY in world coordinates, coloured by range from the sensor.
size_t write_lidar_ply(const std::string& path, const std::vector<LidarSweep>& sweeps);

// Colour for "coloured by distance": Spectral at clamp(d / 80 m, 0, 1) — near red, far blue,
// the same orientation as depth_vis.
std::array<uint8_t, 3> distance_color(float metres);

// Generic writer: n points xyz (3·n floats) with colours rgb (3·n bytes; null = white).
void write_points_ply(const std::string& path, const float* xyz, const uint8_t* rgb, size_t n);

} // namespace dd
