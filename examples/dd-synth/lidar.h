// A 32-beam spinning LiDAR like nuScenes' HDL-32E: beams evenly spaced from −30.67° to +10.67°,
// 1084 azimuth steps per turn (0.33°), 100 m range. Returns get Gaussian range noise
// (σ = 2 cm), random dropouts (more at long range and on glass), and about one beam in 700 gets
// a spurious early return (dust, spray) — points that lie on no surface. The sweep is taken at
// the frame's pose (no motion during the turn). Ring 0 is the lowest beam.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "rig.h"
#include "scene.h"

namespace synth {

struct LidarParams {
    int beams = 32, azimuths = 1084;
    double elev_lo_deg = -30.67, elev_hi_deg = 10.67, max_range = 100;
    double range_sigma = 0.02, dropout = 0.04, spurious = 1.0 / 700;
};

// Points in the sensor frame as nuScenes .pcd.bin rows: x, y, z, intensity (0..255), ring.
std::vector<float> scan(const Scene& s, const Pose& sensor_to_world, const LidarParams& p, uint64_t seed, int frame);

// float32 × 5 little-endian, atomically.
void write_pcd_bin(const std::string& path, const std::vector<float>& points);

} // namespace synth
