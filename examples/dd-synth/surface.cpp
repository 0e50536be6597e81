#include "surface.h"

#include <algorithm>
#include <cmath>

#include "rng.h"

namespace synth {

namespace {

double fract(double x) { return x - std::floor(x); }
double fmod_pos(double x, double m) { return x - m * std::floor(x / m); }
Vec3 gray(double g) { return {g, g, g}; }

uint64_t lattice(int64_t i, int64_t j, uint64_t seed) { return hash(seed, uint64_t(i), uint64_t(j)); }

Surface road(const Scene& s, double x, double y) {
    const double ay = std::fabs(y);
    // Asphalt: large patches plus fine grain.
    const double g = 0.29 + 0.06 * (value_noise(x * 0.35, y * 0.35, 11) - 0.5) + 0.05 * (value_noise(x * 6, y * 6, 12) - 0.5);
    Surface out{{g, g, g * 1.04}, false, false, 0.07};
    const double wear = value_noise(x * 2, y * 2, 13);
    auto paint = [&](Vec3 c) {
        out.albedo = mix(out.albedo, c, 0.75 + 0.25 * wear);
        out.reflectivity = 0.75;
    };
    if (ay > 0.07 && ay < 0.19) paint({0.86, 0.70, 0.22});                                    // double yellow centre
    else if (std::fabs(ay - s.lane_y) < 0.075 && fmod_pos(x, 9) < 3) paint(gray(0.9));        // dashed lane lines
    else if (std::fabs(ay - s.edge_y) < 0.1) paint(gray(0.88));                               // solid edge lines
    else if (x > 30 && x < 34 && ay < s.edge_y && fmod_pos(y, 1.0) < 0.5) paint(gray(0.9));   // zebra crossing
    else if (x > 28.7 && x < 29.1 && y < 0 && y > -s.edge_y) paint(gray(0.9));                // stop line
    return out;
}

Surface verge(double x, double y) {
    const double n = value_noise(x * 0.8, y * 0.8, 21), f = value_noise(x * 5, y * 5, 22);
    return Surface{{0.24 + 0.12 * n, 0.33 + 0.12 * n + 0.05 * f, 0.16 + 0.05 * f}, false, false, 0.15};
}

Surface sidewalk(const Hit& h) {
    if (h.n.z < 0.5) return Surface{gray(0.68 + 0.04 * value_noise(h.p.x * 3, h.p.z * 3, 31)), false, false, 0.3};  // kerb
    const double tile = 1.2, jx = fmod_pos(h.p.x, tile), jy = fmod_pos(h.p.y, tile);
    if (jx < 0.03 || jy < 0.03) return Surface{gray(0.42), false, false, 0.25};
    const uint64_t id = hash(int64_t(std::floor(h.p.x / tile)), int64_t(std::floor(h.p.y / tile)), 32);
    const double g = 0.58 + 0.08 * unit(id) + 0.03 * value_noise(h.p.x * 8, h.p.y * 8, 33);
    return Surface{{g, g * 0.98, g * 0.94}, false, false, 0.3};
}

Surface facade(const Hit& h) {
    const uint64_t b = hash(uint64_t(h.tint), 41);
    static const Vec3 palette[] = {{0.62, 0.33, 0.25}, {0.78, 0.72, 0.60}, {0.55, 0.56, 0.58},
                                   {0.85, 0.83, 0.78}, {0.48, 0.36, 0.28}, {0.70, 0.62, 0.45}};
    Vec3 wall = palette[b % 6] * (0.85 + 0.25 * unit(hash(b, 1)));
    if (h.n.z > 0.5) return Surface{gray(0.22 + 0.05 * value_noise(h.p.x, h.p.y, 42)), false, false, 0.2};  // roof
    const double u = std::fabs(h.n.x) > 0.5 ? h.p.y : h.p.x, z = h.p.z;
    const double floor_h = 3.0 + 0.7 * unit(hash(b, 2)), spacing = 2.2 + 1.4 * unit(hash(b, 3));
    const double win_w = spacing * (0.4 + 0.25 * unit(hash(b, 4))), offset = spacing * unit(hash(b, 5));
    const double top = h.box ? h.box->hi.z : 1e9;
    wall = wall * (0.93 + 0.1 * value_noise(u * 1.5, z * 1.5, b));
    Surface out{wall, false, false, 0.25};
    const double fz = fmod_pos(z, floor_h);
    if (z > top - 0.6) out.albedo = wall * 0.8;  // parapet
    else if (z < floor_h) {
        // Ground floor: shop windows between pillars.
        const double bay = fmod_pos(u - offset, 6.0);
        if (bay > 0.6 && bay < 5.4 && z > 0.5 && z < floor_h - 0.5) out = Surface{{0.10, 0.12, 0.15}, true, false, 0.05};
        else if (z < 0.5) out.albedo = wall * 0.7;
    } else if (fz < 0.18) {
        out.albedo = wall * 0.82;  // floor band
    } else {
        const double cu = fmod_pos(u - offset, spacing);
        if (cu < win_w && fz > 0.85 && fz < 0.85 + 1.55 && z < top - 0.9) {
            const bool frame = cu < 0.07 || cu > win_w - 0.07 || fz < 0.92 || fz > 2.33;
            if (frame) out.albedo = gray(0.85);
            else {
                const double lit = unit(hash(b, uint64_t(std::floor((u - offset) / spacing)), uint64_t(z / floor_h)));
                out = Surface{lit < 0.12 ? Vec3{0.55, 0.5, 0.35} : Vec3{0.12, 0.14, 0.18}, true, false, 0.05};
            }
        }
    }
    return out;
}

Surface car(const Hit& h, bool cabin) {
    static const Vec3 paint[] = {{0.70, 0.08, 0.07}, {0.10, 0.22, 0.55}, {0.88, 0.88, 0.86}, {0.06, 0.06, 0.07},
                                 {0.62, 0.63, 0.65}, {0.10, 0.30, 0.18}, {0.85, 0.68, 0.10}, {0.35, 0.35, 0.37}};
    const Vec3 c = paint[h.tint % 8];
    if (cabin) {
        if (h.n.z > 0.5) return Surface{c, false, false, 0.35};
        return Surface{{0.05, 0.06, 0.08}, true, false, 0.1};
    }
    if (h.p.z < 0.45) return Surface{gray(0.12), false, false, 0.15};  // bumper / sill
    if (std::fabs(h.n.x) > 0.5 && h.box && h.p.z > 0.7 && h.p.z < 0.85 &&
        std::fabs(h.p.y - 0.5 * (h.box->lo.y + h.box->hi.y)) > 0.5 * (h.box->hi.y - h.box->lo.y) - 0.35)
        return Surface{h.n.x > 0 ? Vec3{0.92, 0.92, 0.85} : Vec3{0.75, 0.05, 0.05}, false, false, 0.9};  // lights
    return Surface{c, false, false, 0.35};
}

} // namespace

double value_noise(double x, double y, uint64_t seed) {
    const double fx = std::floor(x), fy = std::floor(y);
    const int64_t i = int64_t(fx), j = int64_t(fy);
    double tx = x - fx, ty = y - fy;
    tx = tx * tx * (3 - 2 * tx);
    ty = ty * ty * (3 - 2 * ty);
    const double a = unit(lattice(i, j, seed)), b = unit(lattice(i + 1, j, seed));
    const double c = unit(lattice(i, j + 1, seed)), d = unit(lattice(i + 1, j + 1, seed));
    return (a + (b - a) * tx) * (1 - ty) + (c + (d - c) * tx) * ty;
}

Surface surface_at(const Scene& s, const Hit& h) {
    switch (h.material) {
    case Material::Ground:
        return std::fabs(h.p.y) < s.road_half ? road(s, h.p.x, h.p.y) : verge(h.p.x, h.p.y);
    case Material::Sidewalk: return sidewalk(h);
    case Material::Facade: return facade(h);
    case Material::CarBody: return car(h, false);
    case Material::CarCabin: return car(h, true);
    case Material::Wheel: return Surface{gray(0.05), false, false, 0.05};
    case Material::Pole: return Surface{gray(0.47 + 0.05 * fract(h.p.z)), false, false, 0.4};
    case Material::Lamp: return Surface{{1.0, 0.95, 0.78}, false, true, 0.5};
    case Material::Sign: {
        static const Vec3 c[] = {{0.10, 0.30, 0.80}, {0.80, 0.10, 0.10}, {0.92, 0.92, 0.90}};
        return Surface{c[h.tint % 3], false, false, 0.95};
    }
    }
    return Surface{};
}

} // namespace synth
