// Readers for LiDAR point clouds and sparse depth maps. Every reader takes untrusted bytes: a
// malformed file is one dd::Error naming the file and the fault, never a crash or a huge
// allocation (tests/fuzz/fuzz_lidar.cpp).
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace dd {

enum class PointFormat {
    NuscenesPcdBin,  // float32 × 5 per point (x, y, z, intensity, ring), little-endian
    KittiBin,        // float32 × 4 per point (x, y, z, reflectance)
    Ply,             // PLY ascii / binary_little_endian / binary_big_endian; vertex x, y, z
    Npy,             // NumPy .npy, shape (N, C) with C >= 3, float32 or float64; columns 0..2 = x, y, z
};
// "nuscenes_pcd_bin", "kitti_bin", "ply", "npy" (the clip.json names).
bool point_format_from_name(const std::string& name, PointFormat* out);
const char* point_format_name(PointFormat f);

// Points as x, y, z triples (3·N floats). Non-finite coordinates are an error.
std::vector<float> read_points(const std::string& path, PointFormat format);
// Same from memory; `name` stands in for the path in messages.
std::vector<float> parse_points(const uint8_t* data, size_t size, PointFormat format, const std::string& name);

enum class DepthFormat {
    Png16,  // single-channel uint16 PNG; depth = value · scale, 0 = no return
    Npy,    // NumPy .npy, shape (H, W), float32 or float64; depth = value · scale, 0 = no return
};
// "png16", "npy".
bool depth_format_from_name(const std::string& name, DepthFormat* out);

struct DepthMap {
    int width = 0, height = 0;
    std::vector<float> depth;  // width·height metres, row-major, 0 = none
};
// Values must be finite and >= 0 after scaling.
DepthMap read_depth_map(const std::string& path, DepthFormat format, float scale);
DepthMap parse_depth_npy(const uint8_t* data, size_t size, float scale, const std::string& name);

} // namespace dd
