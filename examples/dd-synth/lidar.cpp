#include "lidar.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "pipeline/atomic_file.h"
#include "raycast.h"
#include "rng.h"
#include "surface.h"

namespace synth {

std::vector<float> scan(const Scene& s, const Pose& s2w, const LidarParams& p, uint64_t seed, int frame) {
    const Vec3 origin{s2w[3], s2w[7], s2w[11]};
    const int n = p.beams * p.azimuths;
    // Up to two points per beam (a spurious one and the surface); filled in parallel, packed after.
    std::vector<float> slots(size_t(n) * 10, 0.0f);
    std::vector<uint8_t> used(size_t(n) * 2, 0);
#pragma omp parallel for schedule(static)
    for (int k = 0; k < n; ++k) {
        const int a = k / p.beams, ring = k % p.beams;
        const double el = (p.elev_lo_deg + (p.elev_hi_deg - p.elev_lo_deg) * ring / (p.beams - 1)) * M_PI / 180;
        const double az = 2 * M_PI * a / p.azimuths;
        const Vec3 dir{std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};  // sensor frame
        const Ray r{origin, rotate(s2w, dir)};
        const uint64_t key = hash(seed, uint64_t(frame), uint64_t(k), 0x11DA);
        auto put = [&](int slot, double range, double intensity) {
            float* o = &slots[(size_t(k) * 2 + slot) * 5];
            o[0] = float(dir.x * range);
            o[1] = float(dir.y * range);
            o[2] = float(dir.z * range);
            o[3] = float(std::round(std::clamp(intensity, 0.0, 255.0)));
            o[4] = float(ring);
            used[size_t(k) * 2 + slot] = 1;
        };
        Hit h;
        const bool hit = cast(s, r, p.max_range, &h);
        if (unit(hash(key, 1)) < p.spurious) put(0, 0.8 + unit(hash(key, 2)) * ((hit ? h.t : 40) - 0.8), 1 + 4 * unit(hash(key, 3)));
        if (!hit) continue;
        const Surface sf = surface_at(s, h);
        const double far = std::max(0.0, (h.t - 60) / 40);
        const double drop = p.dropout + (sf.glass ? 0.5 : 0.0) + 0.6 * far * far;
        if (unit(hash(key, 4)) < drop) continue;
        const double range = h.t + p.range_sigma * normal(hash(key, 5), hash(key, 6));
        const double cosi = std::fabs(dot(h.n, r.d));
        put(1, range, 255 * sf.reflectivity * (0.3 + 0.7 * cosi) + 2 * normal(hash(key, 7), hash(key, 8)));
    }
    std::vector<float> out;
    for (size_t i = 0; i < used.size(); ++i)
        if (used[i]) out.insert(out.end(), &slots[i * 5], &slots[i * 5] + 5);
    return out;
}

void write_pcd_bin(const std::string& path, const std::vector<float>& points) {
    static_assert(sizeof(float) == 4, "float32");
    std::vector<unsigned char> bytes(points.size() * 4);
    for (size_t i = 0; i < points.size(); ++i) {
        uint32_t u;
        std::memcpy(&u, &points[i], 4);
        for (int b = 0; b < 4; ++b) bytes[i * 4 + b] = uint8_t(u >> (8 * b));  // little-endian on any host
    }
    dd::write_file_atomic(path, bytes);
}

} // namespace synth
