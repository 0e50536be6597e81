#include "cloud_render.h"

#include <cmath>
#include <limits>

#include "image_write.h"
#include "tensor/error.h"

namespace dd {

namespace {

// Rigid inverse of a row-major w2c: camera centre and the camera→world rotation.
void camera_to_world(const std::array<float, 16>& w2c, double R[3][3], double c[3]) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) R[i][j] = w2c[size_t(j * 4 + i)];  // Rᵀ
    for (int i = 0; i < 3; ++i) c[i] = -(R[i][0] * w2c[3] + R[i][1] * w2c[7] + R[i][2] * w2c[11]);
}

} // namespace

std::vector<uint8_t> render_bird_eye(const std::vector<CloudView>& views, int size, float range) {
    if (views.empty() || size < 8 || !(range > 0)) fail("bird's-eye render: nothing to draw");
    std::vector<uint8_t> img(size_t(size) * size_t(size) * 3, 24);
    std::vector<float> height(size_t(size) * size_t(size), -std::numeric_limits<float>::infinity());
    double R0[3][3], c0[3];
    camera_to_world(views[0].w2c, R0, c0);
    // Image axes: up = −y of camera 0, forward = its z axis, right = forward × up.
    const double up[3] = {-R0[0][1], -R0[1][1], -R0[2][1]}, fwd[3] = {R0[0][2], R0[1][2], R0[2][2]};
    const double right[3] = {fwd[1] * up[2] - fwd[2] * up[1], fwd[2] * up[0] - fwd[0] * up[2], fwd[0] * up[1] - fwd[1] * up[0]};
    const double px_per_m = size / (2.0 * range);
    for (const CloudView& v : views) {
        double R[3][3], c[3];
        camera_to_world(v.w2c, R, c);
        const double fx = v.K[0], fy = v.K[4], cx = v.K[2], cy = v.K[5];
        for (int y = 0; y < v.height; ++y)
            for (int x = 0; x < v.width; ++x) {
                const size_t i = size_t(y) * size_t(v.width) + size_t(x);
                const float d = v.depth[i];
                if (!(d > 0) || (v.sky_mask && v.sky_mask[i])) continue;
                const double pc[3] = {(x + 0.5 - cx) / fx * d, (y + 0.5 - cy) / fy * d, d};
                double pw[3];
                for (int k = 0; k < 3; ++k) pw[k] = R[k][0] * pc[0] + R[k][1] * pc[1] + R[k][2] * pc[2] + c[k] - c0[k];
                const double a = pw[0] * right[0] + pw[1] * right[1] + pw[2] * right[2];
                const double b = pw[0] * fwd[0] + pw[1] * fwd[1] + pw[2] * fwd[2];
                const float h = float(pw[0] * up[0] + pw[1] * up[1] + pw[2] * up[2]);
                const int u = int(std::floor(size / 2.0 + a * px_per_m)), w = int(std::floor(size / 2.0 - b * px_per_m));
                if (u < 0 || u >= size || w < 0 || w >= size) continue;
                const size_t o = size_t(w) * size_t(size) + size_t(u);
                if (h <= height[o]) continue;  // the highest point is what a bird sees
                height[o] = h;
                for (int k = 0; k < 3; ++k) img[o * 3 + size_t(k)] = v.rgb ? v.rgb[i * 3 + size_t(k)] : 200;
            }
    }
    // The ego camera as a small white cross.
    for (int k = -4; k <= 4; ++k) {
        const int m = size / 2;
        for (int ch = 0; ch < 3; ++ch) {
            img[(size_t(m) * size_t(size) + size_t(m + k)) * 3 + size_t(ch)] = 255;
            img[(size_t(m + k) * size_t(size) + size_t(m)) * 3 + size_t(ch)] = 255;
        }
    }
    return img;
}

void write_bird_eye_png(const std::string& path, const std::vector<CloudView>& views, int size, float range) {
    const auto img = render_bird_eye(views, size, range);
    write_png_rgb8(path, img.data(), size, size);
}

} // namespace dd
