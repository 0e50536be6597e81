// NumPy .npy output (format 1.0, float32): dd-run's metric depth maps. (Reading .npy depth maps
// and point clouds is lidar_io.h.)
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace dd {

// Writes a C-order little-endian float32 array ('<f4') of the given shape, atomically.
void write_npy_f32(const std::string& path, const float* data, const std::vector<int64_t>& shape);

// The NPY v1.0 bytes (header padded so the data starts at a multiple of 64, as numpy does).
std::vector<uint8_t> encode_npy_f32(const float* data, const std::vector<int64_t>& shape);

} // namespace dd
