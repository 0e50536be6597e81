#include "pipeline/ply_writer.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "pipeline/atomic_file.h"
#include "pipeline/colormap.h"
#include "pipeline/geometry.h"
#include "tensor/error.h"

namespace dd {

namespace {

constexpr size_t kRecord = 15;  // 3 float32 + 3 uint8

void put_point(std::vector<uint8_t>& buf, const double p[3], const uint8_t c[3]) {
    uint8_t rec[kRecord];
    for (int k = 0; k < 3; ++k) {
        const float f = float(p[k]);
        uint32_t bits;
        std::memcpy(&bits, &f, 4);
        for (int b = 0; b < 4; ++b) rec[4 * k + b] = uint8_t(bits >> (8 * b));  // little-endian on any host
    }
    rec[12] = c[0], rec[13] = c[1], rec[14] = c[2];
    buf.insert(buf.end(), rec, rec + kRecord);
}

std::string header(size_t n) {
    return "ply\nformat binary_little_endian 1.0\ncomment drivingdepth.cpp\nelement vertex " + std::to_string(n) +
           "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
           "property uchar blue\nend_header\n";
}

void apply(const Mat4d& m, const double in[3], double out[3]) {
    for (int r = 0; r < 3; ++r) out[r] = m[4 * r] * in[0] + m[4 * r + 1] * in[1] + m[4 * r + 2] * in[2] + m[4 * r + 3];
}

// Inverse of the upper-left 3x3 of K (general, so skew is honoured).
std::array<double, 9> inverse3(const std::array<float, 9>& k, const std::string& what) {
    const double a = k[0], b = k[1], c = k[2], d = k[3], e = k[4], f = k[5], g = k[6], h = k[7], i = k[8];
    const double det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g);
    if (!(std::fabs(det) > 0) || !std::isfinite(det)) fail("%s: intrinsics K are singular", what.c_str());
    return {(e * i - f * h) / det, (c * h - b * i) / det, (b * f - c * e) / det,
            (f * g - d * i) / det, (a * i - c * g) / det, (c * d - a * f) / det,
            (d * h - e * g) / det, (b * g - a * h) / det, (a * e - b * d) / det};
}

bool keep(const CloudView& v, size_t idx) {
    const float z = v.depth[idx];
    return z > 0 && std::isfinite(z) && !(v.sky_mask && v.sky_mask[idx]);
}

} // namespace

std::array<uint8_t, 3> distance_color(float metres) {
    return spectral_rgb8(std::min(std::max(metres / 80.0f, 0.0f), 1.0f));
}

size_t write_depth_point_cloud_ply(const std::string& path, const std::vector<CloudView>& views) {
    size_t total = 0;
    for (size_t vi = 0; vi < views.size(); ++vi) {
        const CloudView& v = views[vi];
        if (!v.depth || v.width <= 0 || v.height <= 0)
            fail("%s: view %zu has no depth map (%dx%d)", path.c_str(), vi, v.width, v.height);
        if (v.stride < 1) fail("%s: view %zu: stride must be >= 1 (got %d)", path.c_str(), vi, v.stride);
        for (int y = 0; y < v.height; y += v.stride)
            for (int x = 0; x < v.width; x += v.stride) total += keep(v, size_t(y) * v.width + x);
    }
    AtomicFile f(path);
    const std::string h = header(total);
    f.write(h.data(), h.size());
    std::vector<uint8_t> buf;
    for (size_t vi = 0; vi < views.size(); ++vi) {
        const CloudView& v = views[vi];
        const std::string what = path + ": view " + std::to_string(vi);
        const std::array<double, 9> kinv = inverse3(v.K, what);
        const Mat4d c2w = inverse_general(to_double(v.w2c), what + " world-to-camera pose");
        for (int y = 0; y < v.height; y += v.stride) {
            buf.clear();
            for (int x = 0; x < v.width; x += v.stride) {
                const size_t idx = size_t(y) * v.width + x;
                if (!keep(v, idx)) continue;
                const double z = v.depth[idx], u = x + 0.5, w = y + 0.5;
                const double cam[3] = {z * (kinv[0] * u + kinv[1] * w + kinv[2]), z * (kinv[3] * u + kinv[4] * w + kinv[5]),
                                       z * (kinv[6] * u + kinv[7] * w + kinv[8])};
                double world[3];
                apply(c2w, cam, world);
                const std::array<uint8_t, 3> c =
                    v.rgb ? std::array<uint8_t, 3>{v.rgb[3 * idx], v.rgb[3 * idx + 1], v.rgb[3 * idx + 2]}
                          : distance_color(float(z));
                put_point(buf, world, c.data());
            }
            f.write(buf.data(), buf.size());
        }
    }
    f.commit();
    return total;
}

size_t write_lidar_ply(const std::string& path, const std::vector<LidarSweep>& sweeps) {
    size_t total = 0;
    for (size_t s = 0; s < sweeps.size(); ++s) {
        if (sweeps[s].n && !sweeps[s].xyz) fail("%s: LiDAR sweep %zu has no points", path.c_str(), s);
        for (size_t i = 0; i < sweeps[s].n; ++i) {
            const float* p = sweeps[s].xyz + 3 * i;
            total += std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
        }
    }
    AtomicFile f(path);
    const std::string h = header(total);
    f.write(h.data(), h.size());
    std::vector<uint8_t> buf;
    for (const LidarSweep& s : sweeps) {
        const Mat4d m = to_double(s.sensor_to_world);
        buf.clear();
        for (size_t i = 0; i < s.n; ++i) {
            const float* p = s.xyz + 3 * i;
            if (!(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]))) continue;
            const double in[3] = {p[0], p[1], p[2]};
            double world[3];
            apply(m, in, world);
            const std::array<uint8_t, 3> c = distance_color(float(std::sqrt(in[0] * in[0] + in[1] * in[1] + in[2] * in[2])));
            put_point(buf, world, c.data());
        }
        f.write(buf.data(), buf.size());
    }
    f.commit();
    return total;
}

void write_points_ply(const std::string& path, const float* xyz, const uint8_t* rgb, size_t n) {
    if (n && !xyz) fail("%s: no points to write", path.c_str());
    AtomicFile f(path);
    const std::string h = header(n);
    f.write(h.data(), h.size());
    std::vector<uint8_t> buf;
    buf.reserve(std::min<size_t>(n, 65536) * kRecord);
    static const uint8_t white[3] = {255, 255, 255};
    for (size_t i = 0; i < n; ++i) {
        const double p[3] = {xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]};
        put_point(buf, p, rgb ? rgb + 3 * i : white);
        if (buf.size() >= 65536 * kRecord) f.write(buf.data(), buf.size()), buf.clear();
    }
    f.write(buf.data(), buf.size());
    f.commit();
}

} // namespace dd
