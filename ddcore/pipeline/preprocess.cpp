#include "pipeline/preprocess.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "pipeline/image_io.h"
#include "tensor/error.h"

namespace dd {

void normalize_image(const unsigned char* rgb, int W, int H, const std::array<float, 3>& mean,
                     const std::array<float, 3>& std, float* chw) {
    const size_t plane = size_t(W) * H;
    for (size_t i = 0; i < plane; ++i)
        for (int c = 0; c < 3; ++c) {
            const float x = float(rgb[i * 3 + c]) / 255.0f;  // fp32, as the reference
            chw[c * plane + i] = (x - mean[c]) / std[c];
        }
}

std::array<float, 9> scale_intrinsics(const std::array<float, 9>& K, int w, int h, int W, int H) {
    const float sx = float(W) / float(w), sy = float(H) / float(h);
    std::array<float, 9> k = K;
    for (int j = 0; j < 3; ++j) {
        k[j] = K[j] * sx;
        k[3 + j] = K[3 + j] * sy;
    }
    return k;
}

Mat4 world_to_camera(const Mat4& pose, PoseConvention convention) {
    if (convention == PoseConvention::WorldToCam) return pose;
    return to_float(inverse_general(to_double(pose), "pose"));
}

std::vector<float> normalize_extrinsics(const std::vector<float>& w2c, int S) {
    if (S <= 0 || w2c.size() != size_t(S) * 16)
        fail("normalize_extrinsics: expected %d x 16 values, got %zu", S, w2c.size());
    Mat4 m0;
    std::copy(w2c.begin(), w2c.begin() + 16, m0.begin());
    const Mat4 ref = rigid_inverse(m0);
    std::vector<float> out(w2c.size());
    std::vector<float> dist(S);
    for (int s = 0; s < S; ++s) {
        const float* a = w2c.data() + size_t(s) * 16;
        float* o = out.data() + size_t(s) * 16;
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) {
                float acc = 0;
                for (int k = 0; k < 4; ++k) acc += a[i * 4 + k] * ref[k * 4 + j];
                o[i * 4 + j] = acc;
            }
        Mat4 n;
        std::copy(o, o + 16, n.begin());
        const Mat4 c2w = rigid_inverse(n);
        dist[s] = std::sqrt(c2w[3] * c2w[3] + c2w[7] * c2w[7] + c2w[11] * c2w[11]);
    }
    std::vector<float> sorted = dist;
    std::nth_element(sorted.begin(), sorted.begin() + (S - 1) / 2, sorted.end());
    const float m = std::max(sorted[(S - 1) / 2], 0.1f);  // torch.median: the lower middle value
    for (int s = 0; s < S; ++s)
        for (int i = 0; i < 3; ++i) out[size_t(s) * 16 + i * 4 + 3] /= m;
    return out;
}

size_t project_points(const float* xyz, size_t n, const Mat4d& T, const std::array<float, 9>& K, int W, int H,
                      float min_depth, float max_depth, float* depth) {
    size_t written = 0;
    for (size_t i = 0; i < n; ++i) {
        const double px = xyz[i * 3], py = xyz[i * 3 + 1], pz = xyz[i * 3 + 2];
        float c[3];
        for (int r = 0; r < 3; ++r) c[r] = float(T[r * 4] * px + T[r * 4 + 1] * py + T[r * 4 + 2] * pz + T[r * 4 + 3]);
        const float z = c[2];
        if (!(z > min_depth && z < max_depth)) continue;
        const double x = c[0], y = c[1], zd = z;
        const double u = (K[0] * x + K[1] * y + K[2] * zd) / zd;
        const double v = (K[3] * x + K[4] * y + K[5] * zd) / zd;
        // astype(int) truncates toward zero, so (−1, 0) is column 0; test before casting.
        if (!(u > -1.0 && u < W && v > -1.0 && v < H)) continue;
        float& d = depth[size_t(int(v)) * W + size_t(int(u))];
        if (d == 0 || z < d) d = z;
        ++written;
    }
    return written;
}

void resize_sparse_depth(const float* src, int w, int h, float* dst, int W, int H, float min_depth, float max_depth) {
    std::fill(dst, dst + size_t(W) * H, 0.0f);
    for (int y = 0; y < h; ++y) {
        const int ty = int((int64_t(2 * y + 1) * H) / (int64_t(2) * h));
        for (int x = 0; x < w; ++x) {
            const float z = src[size_t(y) * w + x];
            if (!(z > min_depth && z < max_depth)) continue;
            const int tx = int((int64_t(2 * x + 1) * W) / (int64_t(2) * w));
            float& d = dst[size_t(ty) * W + tx];
            if (d == 0 || z < d) d = z;
        }
    }
}

namespace {

std::string image_label(const RawClip& clip, int s) {
    const RawView& v = clip.images[size_t(s)];
    return strfmt("image %d (frame %d, view %d%s%s)", s, s / clip.views, s % clip.views, v.name.empty() ? "" : ", ",
                  v.name.c_str());
}

void validate(const RawClip& clip, int W, int H, const std::array<float, 3>& std, float min_depth, float max_depth) {
    if (W <= 0 || H <= 0) fail("preprocess: target size must be positive, got %dx%d", W, H);
    if (!(std[0] != 0 && std[1] != 0 && std[2] != 0)) fail("preprocess: normalisation std must be non-zero");
    if (!(min_depth >= 0 && max_depth > min_depth))
        fail("preprocess: depth range must satisfy 0 <= min < max, got %g, %g", min_depth, max_depth);
    if (clip.frames <= 0 || clip.views <= 0)
        fail("clip: needs at least one frame and one view, got %d x %d", clip.frames, clip.views);
    const int S = clip.frames * clip.views;
    if (clip.images.size() != size_t(S))
        fail("clip: %d frames x %d views need %d images, got %zu", clip.frames, clip.views, S, clip.images.size());
    if (!clip.lidar.empty() && clip.lidar.size() != size_t(clip.frames))
        fail("clip: lidar must be empty or one entry per frame (%d), got %zu", clip.frames, clip.lidar.size());
    for (int s = 0; s < S; ++s) {
        const RawView& v = clip.images[size_t(s)];
        const std::string who = image_label(clip, s);
        if (v.width <= 0 || v.height <= 0 || v.rgb.size() != size_t(v.width) * v.height * 3)
            fail("%s: rgb: expected %dx%dx3 bytes, got %zu", who.c_str(), v.width, v.height, v.rgb.size());
        std::string why = intrinsics_problem(v.K);
        if (!why.empty()) fail("%s: K: %s", who.c_str(), why.c_str());
        why = pose_problem(v.pose);
        if (!why.empty()) fail("%s: pose: %s", who.c_str(), why.c_str());
        if (!v.sparse_depth.empty()) {
            if (v.sparse_depth.size() != size_t(v.width) * v.height)
                fail("%s: sparse_depth: expected %dx%d values (the image size), got %zu", who.c_str(), v.width,
                     v.height, v.sparse_depth.size());
            for (size_t i = 0; i < v.sparse_depth.size(); ++i)
                if (!std::isfinite(v.sparse_depth[i]) || v.sparse_depth[i] < 0)
                    fail("%s: sparse_depth: value at row %zu, column %zu is not a finite depth >= 0", who.c_str(),
                         i / size_t(v.width), i % size_t(v.width));
        }
    }
    for (size_t t = 0; t < clip.lidar.size(); ++t) {
        const RawLidar& l = clip.lidar[t];
        if (!l.present) continue;
        const std::string why = pose_problem(l.sensor_to_world);
        if (!why.empty()) fail("frame %zu: lidar sensor_to_world: %s", t, why.c_str());
        if (!l.sensor_to_camera.empty() && l.sensor_to_camera.size() != size_t(clip.views))
            fail("frame %zu: lidar sensor_to_camera: expected one matrix per view (%d), got %zu", t, clip.views,
                 l.sensor_to_camera.size());
        for (size_t v = 0; v < l.sensor_to_camera.size(); ++v) {
            const std::string w = pose_problem(l.sensor_to_camera[v]);
            if (!w.empty()) fail("frame %zu: lidar sensor_to_camera[%zu]: %s", t, v, w.c_str());
        }
        if (l.xyz.size() % 3 != 0) fail("frame %zu: lidar xyz: %zu values is not a multiple of 3", t, l.xyz.size());
        for (size_t i = 0; i < l.xyz.size(); ++i)
            if (!std::isfinite(l.xyz[i])) fail("frame %zu: lidar point %zu is not finite", t, i / 3);
    }
}

} // namespace

ClipData preprocess_clip(const RawClip& clip, int W, int H, const std::array<float, 3>& mean,
                         const std::array<float, 3>& std, float min_depth, float max_depth) {
    validate(clip, W, H, std, min_depth, max_depth);
    const int T = clip.frames, V = clip.views, S = T * V;
    const size_t plane = size_t(W) * H;

    ClipData out;
    out.T = T;
    out.V = V;
    out.H = H;
    out.W = W;
    out.images.resize(size_t(S) * 3 * plane);
    out.rgb8.resize(size_t(S) * plane * 3);
    out.w2c_absolute.resize(size_t(S) * 16);
    out.K.resize(size_t(S) * 9);

    // Per frame: point cloud, per-view depth maps, or nothing; a clip has LiDAR for all or none.
    std::vector<int> source(T, 0);  // 0 none, 1 points, 2 depth maps
    for (int t = 0; t < T; ++t) {
        if (size_t(t) < clip.lidar.size() && clip.lidar[size_t(t)].present) source[t] = 1;
        else
            for (int v = 0; v < V; ++v)
                if (!clip.images[size_t(t) * V + v].sparse_depth.empty()) source[t] = 2;
    }
    const bool any = std::any_of(source.begin(), source.end(), [](int s) { return s != 0; });
    if (any)
        for (int t = 0; t < T; ++t)
            if (source[t] == 0) {
                const int with = int(std::find_if(source.begin(), source.end(), [](int s) { return s != 0; }) - source.begin());
                fail("frame %d: no LiDAR (neither a point cloud nor per-view sparse depth), but frame %d has; give "
                     "LiDAR for every frame or for none", t, with);
            }

    int err_s = -1;
    std::string err_msg;
#pragma omp parallel for schedule(dynamic, 1)
    for (int s = 0; s < S; ++s) {
        try {
            const RawView& v = clip.images[size_t(s)];
            unsigned char* rgb = out.rgb8.data() + size_t(s) * plane * 3;
            resize_area(v.rgb.data(), v.width, v.height, 3, rgb, W, H);
            normalize_image(rgb, W, H, mean, std, out.images.data() + size_t(s) * 3 * plane);
            const std::array<float, 9> K = scale_intrinsics(v.K, v.width, v.height, W, H);
            std::copy(K.begin(), K.end(), out.K.begin() + size_t(s) * 9);
            const Mat4 w2c = world_to_camera(v.pose, v.convention);
            std::copy(w2c.begin(), w2c.end(), out.w2c_absolute.begin() + size_t(s) * 16);
        } catch (const Error& e) {
#pragma omp critical(dd_preprocess_error)
            if (err_s < 0 || s < err_s) err_s = s, err_msg = e.what();
        }
    }
    if (err_s >= 0) fail("%s: %s", image_label(clip, err_s).c_str(), err_msg.c_str());
    out.w2c = normalize_extrinsics(out.w2c_absolute, S);

    if (!any) return out;
    out.sparse_depth.assign(size_t(S) * plane, 0.0f);
#pragma omp parallel for schedule(dynamic, 1)
    for (int s = 0; s < S; ++s) {
        const int t = s / V, v = s % V;
        float* depth = out.sparse_depth.data() + size_t(s) * plane;
        const std::array<float, 9> K = [&] {
            std::array<float, 9> k;
            std::copy(out.K.begin() + size_t(s) * 9, out.K.begin() + size_t(s) * 9 + 9, k.begin());
            return k;
        }();
        if (source[t] == 1) {
            const RawLidar& l = clip.lidar[size_t(t)];
            Mat4d T_sc;
            if (!l.sensor_to_camera.empty()) {
                T_sc = to_double(l.sensor_to_camera[size_t(v)]);
            } else {
                Mat4 w2c;
                std::copy(out.w2c_absolute.begin() + size_t(s) * 16, out.w2c_absolute.begin() + size_t(s) * 16 + 16,
                          w2c.begin());
                T_sc = mul(to_double(w2c), to_double(l.sensor_to_world));
            }
            project_points(l.xyz.data(), l.xyz.size() / 3, T_sc, K, W, H, min_depth, max_depth, depth);
        } else {
            const RawView& rv = clip.images[size_t(s)];
            if (!rv.sparse_depth.empty())
                resize_sparse_depth(rv.sparse_depth.data(), rv.width, rv.height, depth, W, H, min_depth, max_depth);
        }
    }
    for (int t = 0; t < T; ++t) {
        const float* f = out.sparse_depth.data() + size_t(t) * V * plane;
        if (std::any_of(f, f + size_t(V) * plane, [](float d) { return d > 0; })) continue;
        const size_t points = source[t] == 1 ? clip.lidar[size_t(t)].xyz.size() / 3 : 0;
        if (source[t] == 1 && points == 0)
            fail("frame %d: the LiDAR point cloud holds no points; the depth prompt needs at least one", t);
        if (source[t] == 1)
            fail("frame %d: none of the point cloud's %zu points lands in any view (%g < z < %g m, inside the %dx%d "
                 "image); the depth prompt needs at least one", t, points, min_depth, max_depth, W, H);
        fail("frame %d: the views' sparse depth maps hold no depth in %g < z < %g m; the depth prompt needs at least one",
             t, min_depth, max_depth);
    }
    return out;
}

} // namespace dd
