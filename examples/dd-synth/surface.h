// What a hit point looks like: procedural albedo (asphalt, lane markings, paving, facades with
// window grids, car paint) and what the LiDAR sees there (reflectivity, glass).
#pragma once
#include "raycast.h"

namespace synth {

struct Surface {
    Vec3 albedo;         // display-space RGB in [0, 1]
    bool glass = false;  // windows: mirror the sky in images, often no LiDAR return
    bool emissive = false;
    double reflectivity = 0.2;  // LiDAR intensity factor in [0, 1]
};

Surface surface_at(const Scene& s, const Hit& h);

// Smooth value noise in [0, 1] on a unit lattice (deterministic, seedable).
double value_noise(double x, double y, uint64_t seed);

} // namespace synth
