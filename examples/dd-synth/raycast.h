// Analytic ray casting against the scene: the z = 0 ground plane and axis-aligned boxes (slab
// test), objects' bounds first. Rays need not be unit length: t is in units of the direction, so
// a camera ray K⁻¹(u, v, 1) rotated to the world gives the camera-z depth as t directly.
#pragma once
#include "scene.h"

namespace synth {

struct Ray {
    Vec3 o, d;
};

struct Hit {
    double t = 0;
    Vec3 p, n;              // point and outward unit normal
    Material material = Material::Ground;
    int tint = 0;
    const Box* box = nullptr;  // null for the ground
};

// The nearest hit with eps < t < t_max; false when the ray escapes (sky).
bool cast(const Scene& s, const Ray& r, double t_max, Hit* hit);
// Whether anything lies on the ray with eps < t < t_max (shadows).
bool occluded(const Scene& s, const Ray& r, double t_max);

} // namespace synth
