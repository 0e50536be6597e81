#include "render.h"

#include <algorithm>
#include <cmath>

#include "raycast.h"
#include "surface.h"

namespace synth {

namespace {

const Vec3 kSun = normalize({-0.45, 0.35, 0.62});
const Vec3 kHorizon{0.80, 0.85, 0.92}, kZenith{0.30, 0.50, 0.86};

double smoothstep(double a, double b, double x) {
    const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
    return t * t * (3 - 2 * t);
}

Vec3 sky(const Vec3& dir) {
    const Vec3 d = normalize(dir);
    Vec3 c = mix(kHorizon, kZenith, smoothstep(0.0, 0.6, d.z));
    if (d.z > 0.02) {
        // Clouds: noise on a plane far above, thinning towards the horizon.
        const double px = d.x / d.z * 0.6, py = d.y / d.z * 0.6;
        const double n = 0.65 * value_noise(px, py, 91) + 0.35 * value_noise(px * 3, py * 3, 92);
        c = mix(c, Vec3{0.96, 0.96, 0.97}, smoothstep(0.55, 0.8, n) * smoothstep(0.02, 0.2, d.z) * 0.85);
    }
    if (dot(d, kSun) > 0.9993) c = {1.0, 0.98, 0.9};
    return c;
}

Vec3 shade(const Scene& s, const Ray& r, const Hit& h) {
    const Surface sf = surface_at(s, h);
    if (sf.emissive) return sf.albedo;
    const double sun = dot(h.n, kSun);
    const bool lit = sun > 0 && !occluded(s, Ray{h.p + h.n * 1e-4, kSun}, 1e4);
    const double light = 0.42 + 0.12 * h.n.z + (lit ? 0.7 * sun : 0.0);
    Vec3 c = sf.albedo * light;
    if (sf.glass) {
        const Vec3 d = normalize(r.d);
        c = c + sky(d - h.n * (2 * dot(d, h.n))) * 0.22;
    }
    const double dist = h.t * length(r.d);
    return mix(c, kHorizon, 1 - std::exp(-dist / 700));
}

uint8_t to_u8(double v) { return uint8_t(std::lround(std::clamp(v, 0.0, 1.0) * 255)); }

} // namespace

View render_view(const Scene& s, const std::array<double, 9>& K, const Pose& c2w, int W, int H, bool rgb) {
    View v;
    v.width = W;
    v.height = H;
    v.depth.assign(size_t(W) * H, 0.0f);
    if (rgb) v.rgb.assign(size_t(W) * H * 3, 0);
    const Vec3 origin{c2w[3], c2w[7], c2w[11]};
    // Every pixel is independent, so the result does not depend on the thread count.
#pragma omp parallel for schedule(dynamic, 4)
    for (int y = 0; y < H; ++y) {
        for (int x = 0; x < W; ++x) {
            // K⁻¹ (u, v, 1) for a K without skew: camera z of the direction is 1, so t = depth.
            const double cy = (y + 0.5 - K[5]) / K[4], cx = (x + 0.5 - K[2] - K[1] * cy) / K[0];
            const Ray r{origin, rotate(c2w, {cx, cy, 1.0})};
            Hit h;
            const bool hit = cast(s, r, 5000, &h);
            const size_t i = size_t(y) * W + x;
            if (hit) v.depth[i] = float(h.t);
            if (!rgb) continue;
            const Vec3 c = hit ? shade(s, r, h) : sky(r.d);
            v.rgb[i * 3] = to_u8(c.x);
            v.rgb[i * 3 + 1] = to_u8(c.y);
            v.rgb[i * 3 + 2] = to_u8(c.z);
        }
    }
    return v;
}

} // namespace synth
