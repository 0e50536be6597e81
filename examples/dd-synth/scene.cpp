#include "scene.h"

#include <algorithm>

#include "rng.h"

namespace synth {

namespace {

// Appends boxes as one object (their common bound is what a ray tests first).
void add_object(Scene& s, const std::vector<Box>& parts) {
    Object o;
    o.first = int(s.boxes.size());
    o.count = int(parts.size());
    o.lo = parts[0].lo;
    o.hi = parts[0].hi;
    for (const Box& b : parts) {
        for (int k = 0; k < 3; ++k) {
            o.lo[k] = std::min(o.lo[k], b.lo[k]);
            o.hi[k] = std::max(o.hi[k], b.hi[k]);
        }
        s.boxes.push_back(b);
    }
    s.objects.push_back(o);
}

Box box(double x0, double x1, double y0, double y1, double z0, double z1, Material m, int tint = 0) {
    return Box{{std::min(x0, x1), std::min(y0, y1), std::min(z0, z1)},
               {std::max(x0, x1), std::max(y0, y1), std::max(z0, z1)}, m, tint};
}

// A box car centred at (cx, cy), facing +x (dir 1) or −x (dir −1): body, cabin, four wheels.
void add_car(Scene& s, Rng& r, double cx, double cy, int dir) {
    const bool van = r.chance(0.2);
    const double L = van ? r.uniform(4.6, 5.2) : r.uniform(3.9, 4.8), W = r.uniform(1.7, 1.9);
    const double body_top = van ? 1.25 : 1.0, cabin_top = van ? 2.0 : r.uniform(1.4, 1.5);
    const int tint = r.below(8);
    const double hl = L / 2, hw = W / 2;
    std::vector<Box> parts;
    parts.push_back(box(cx - hl, cx + hl, cy - hw, cy + hw, 0.32, body_top, Material::CarBody, tint));
    // The cabin sits towards the rear (vans: almost the whole length).
    const double c0 = van ? -hl + 0.1 : -hl * 0.55, c1 = van ? hl * 0.6 : hl * 0.3;
    parts.push_back(box(cx + dir * c0, cx + dir * c1, cy - hw + 0.08, cy + hw - 0.08, body_top, cabin_top,
                        Material::CarCabin, tint));
    for (int ax = -1; ax <= 1; ax += 2)
        for (int side = -1; side <= 1; side += 2) {
            const double wx = cx + ax * (hl - 0.8), wy0 = cy + side * (hw - 0.27), wy1 = cy + side * (hw - 0.03);
            parts.push_back(box(wx - 0.33, wx + 0.33, wy0, wy1, 0.0, 0.64, Material::Wheel));
        }
    add_object(s, parts);
}

// Cars along a lane from x0 to x1, gaps drawn from [gap_lo, gap_hi], skipping [keep0, keep1].
void add_lane(Scene& s, Rng& r, double y, int dir, double x0, double x1, double gap_lo, double gap_hi, double p,
              double keep0 = 1e9, double keep1 = -1e9) {
    for (double x = x0 + r.uniform(0, gap_hi); x < x1; x += r.uniform(gap_lo, gap_hi)) {
        if (x + 3 > keep0 && x - 3 < keep1) continue;
        if (r.chance(p)) add_car(s, r, x, y + r.uniform(-0.15, 0.15), dir);
    }
}

} // namespace

Scene make_scene(uint64_t seed, double drive_m) {
    Scene s;
    Rng r(hash(seed, 0x5CE7E));
    const double X0 = s.x_min, X1 = s.x_max;

    // Sidewalks (their road-side faces are the 15 cm kerbs).
    for (int side = -1; side <= 1; side += 2)
        add_object(s, {box(X0 - 15, X1 + 15, side * s.road_half, side * s.walk_outer, 0, 0.15, Material::Sidewalk)});

    // Buildings on both sides, with alleys and setbacks, and one across each end of the street.
    int building = 0;
    for (int side = -1; side <= 1; side += 2) {
        for (double x = X0; x < X1 - 3;) {
            if (r.chance(0.2)) x += r.uniform(2.5, 6);  // an alley
            const double w = std::min(r.uniform(8, 22), X1 - x);
            const double back = r.chance(0.5) ? 0 : r.uniform(0.5, 3), h = r.uniform(6, 24);
            const double y0 = side * (s.walk_outer + back), y1 = side * (s.walk_outer + back + r.uniform(10, 16));
            add_object(s, {box(x, x + w, y0, y1, 0, h, Material::Facade, building++)});
            x += w;
        }
    }
    add_object(s, {box(X1, X1 + 14, -45, 45, 0, r.uniform(18, 30), Material::Facade, building++)});
    add_object(s, {box(X0 - 14, X0, -45, 45, 0, r.uniform(14, 26), Material::Facade, building++)});
    // A taller back row closes the block, so every ray below the horizon meets something.
    for (int side = -1; side <= 1; side += 2)
        add_object(s, {box(X0 - 14, X1 + 14, side * 45, side * 50, 0, r.uniform(20, 30), Material::Facade, building++)});

    // Street lights (pole, arm over the road, lamp), staggered on the two sides.
    for (int side = -1; side <= 1; side += 2) {
        const double py = side * (s.road_half + 0.5);
        for (double x = X0 + 6 + (side > 0 ? 12 : 0); x < X1 - 4; x += 24) {
            const double arm = py - side * 1.7;
            add_object(s, {box(x - 0.08, x + 0.08, py - 0.08, py + 0.08, 0, 7.0, Material::Pole),
                           box(x - 0.06, x + 0.06, py, arm, 6.86, 7.0, Material::Pole),
                           box(x - 0.15, x + 0.15, arm, arm + side * 0.55, 6.7, 6.86, Material::Lamp)});
        }
        // Signs facing the oncoming traffic on that side.
        for (double x = X0 + 15 + r.uniform(0, 10); x < X1 - 4; x += r.uniform(25, 45)) {
            const double sy = side * (s.road_half + 0.35), face = side > 0 ? 1 : -1;
            add_object(s, {box(x - 0.04, x + 0.04, sy - 0.04, sy + 0.04, 0, 2.2, Material::Pole),
                           box(x - face * 0.06, x - face * 0.02, sy - 0.32, sy + 0.32, 2.0, 2.64, Material::Sign, r.below(3))});
        }
    }

    // Parked cars in the strips beyond the edge lines; traffic in the four lanes (right-hand
    // traffic: the ego drives +x in the lane at y = −1.75).
    const double park = 7.7;
    add_lane(s, r, -park, 1, X0 + 4, X1 - 4, 5.4, 8.5, 0.65);
    add_lane(s, r, park, -1, X0 + 4, X1 - 4, 5.4, 8.5, 0.65);
    add_lane(s, r, -1.75, 1, X0 + 4, X1 - 6, 9, 22, 0.8, -8, drive_m + 12);
    add_lane(s, r, -5.25, 1, X0 + 4, X1 - 6, 9, 22, 0.6);
    add_lane(s, r, 1.75, -1, X0 + 4, X1 - 6, 9, 22, 0.6);
    add_lane(s, r, 5.25, -1, X0 + 4, X1 - 6, 9, 22, 0.5);
    build_bvh(s);
    return s;
}

} // namespace synth
