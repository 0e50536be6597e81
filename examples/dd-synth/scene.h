// The procedural street: a flat ground plane (road with lane markings, verges) plus axis-aligned
// boxes (sidewalks whose road-side faces are the kerbs, buildings, cars, poles, signs), grouped
// into objects with a bounding box so a ray skips whole cars and buildings at once.
// World frame: x along the street (the direction of travel), y to the left, z up, metres.
#pragma once
#include <cstdint>
#include <vector>

#include "bvh.h"
#include "vec.h"

namespace synth {

enum class Material : uint8_t {
    Ground,    // the z = 0 plane: road surface, markings, verges (textured by position)
    Sidewalk,  // paving on top, kerb stone on the sides
    Facade,    // buildings: wall colour `tint`, window grid
    CarBody,   // paint colour `tint`
    CarCabin,  // paint on the roof, glass on the sides
    Wheel,
    Pole,
    Lamp,
    Sign,      // colour `tint`
};

struct Box {
    Vec3 lo, hi;
    Material material;
    int tint = 0;  // palette index or per-building variation
};

struct Object {
    Vec3 lo, hi;           // bound of its boxes
    int first = 0, count = 0;
};

struct Scene {
    std::vector<Box> boxes;
    std::vector<Object> objects;
    std::vector<BvhNode> bvh;  // over objects; node 0 is the root
    // Street layout (shared by the generator and the ground texture).
    double road_half = 8.5;     // kerb line |y|
    double walk_outer = 12.0;   // back of the sidewalk |y|
    double lane_y = 3.5;        // dashed lane lines at ±lane_y; the centre line at 0
    double edge_y = 7.0;        // solid edge lines (parking strip beyond)
    double x_min = -90, x_max = 130;  // the street's ends (a building closes each end)
};

// Everything from the seed: building widths, heights, setbacks and colours; parked and lane
// cars; street lights and signs. The ego lane (y = −1.75) is kept clear for x in
// [−8, drive_m + 12], where the ego drives from x = 0 to drive_m.
Scene make_scene(uint64_t seed, double drive_m);

} // namespace synth
