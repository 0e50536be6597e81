#include "api_clip.h"

#include <cmath>
#include <cstring>

#include "tensor/error.h"

namespace dd {

namespace {

template <size_t N>
void copy_finite(std::array<float, N>& dst, const float* src, const std::string& field) {
    for (size_t i = 0; i < N; ++i) {
        if (!std::isfinite(src[i])) fail("%s[%zu] is not a finite number", field.c_str(), i);
        dst[i] = src[i];
    }
}

RawView view_from_c(const dd_view& v, const std::string& field) {
    RawView r;
    if (!v.pixels) fail("%s.pixels is NULL", field.c_str());
    if (v.width <= 0 || v.height <= 0) fail("%s: image size %dx%d must be positive", field.c_str(), v.width, v.height);
    if (v.format != DD_PIXEL_RGB8 && v.format != DD_PIXEL_RGB_F32) fail("%s.format: unknown pixel format %d", field.c_str(), int(v.format));
    const size_t px = v.format == DD_PIXEL_RGB8 ? 3 : 3 * sizeof(float);
    const size_t row = size_t(v.width) * px;
    const size_t stride = v.stride_bytes ? size_t(v.stride_bytes) : row;
    if (v.stride_bytes < 0 || stride < row)
        fail("%s.stride_bytes: %d is less than a row (%zu bytes)", field.c_str(), v.stride_bytes, row);
    r.width = v.width;
    r.height = v.height;
    r.rgb.resize(size_t(v.width) * size_t(v.height) * 3);
    const unsigned char* base = static_cast<const unsigned char*>(v.pixels);
    for (int y = 0; y < v.height; ++y) {
        const unsigned char* src = base + size_t(y) * stride;
        unsigned char* dst = &r.rgb[size_t(y) * size_t(v.width) * 3];
        if (v.format == DD_PIXEL_RGB8) {
            std::memcpy(dst, src, row);
        } else {
            for (int i = 0; i < v.width * 3; ++i) {
                float f;
                std::memcpy(&f, src + size_t(i) * sizeof(float), sizeof f);
                if (!std::isfinite(f)) fail("%s.pixels: row %d holds a non-finite value", field.c_str(), y);
                dst[i] = (unsigned char)std::lround(std::fmin(std::fmax(f, 0.0f), 1.0f) * 255.0f);
            }
        }
    }
    copy_finite(r.K, v.K, field + ".K");
    copy_finite(r.pose, v.pose, field + ".pose");
    if (v.convention != DD_POSE_CAM_TO_WORLD && v.convention != DD_POSE_WORLD_TO_CAM)
        fail("%s.convention: unknown pose convention %d", field.c_str(), int(v.convention));
    r.convention = v.convention == DD_POSE_CAM_TO_WORLD ? PoseConvention::CamToWorld : PoseConvention::WorldToCam;
    if (v.sparse_depth) {
        r.sparse_depth.assign(v.sparse_depth, v.sparse_depth + size_t(v.width) * size_t(v.height));
        for (float d : r.sparse_depth)
            if (!std::isfinite(d)) fail("%s.sparse_depth holds a non-finite value", field.c_str());
    }
    r.name = field;
    return r;
}

} // namespace

RawClip raw_clip_from_c(const dd_clip& c) {
    if (c.frames <= 0 || c.views <= 0) fail("clip: frames (%d) and views (%d) must be positive", c.frames, c.views);
    if (!c.images) fail("clip.images is NULL");
    RawClip r;
    r.frames = c.frames;
    r.views = c.views;
    for (int i = 0; i < c.frames * c.views; ++i) r.images.push_back(view_from_c(c.images[i], strfmt("clip.images[%d]", i)));
    if (c.lidar) {
        for (int t = 0; t < c.frames; ++t) {
            const dd_lidar& l = c.lidar[t];
            const std::string field = strfmt("clip.lidar[%d]", t);
            RawLidar rl;
            if (l.n_points > 0 && !l.points) fail("%s.points is NULL", field.c_str());
            if (l.n_points > 0 && l.stride < 3) fail("%s.stride: %zu, must be at least 3", field.c_str(), l.stride);
            rl.xyz.reserve(l.n_points * 3);
            for (size_t p = 0; p < l.n_points; ++p)
                for (int k = 0; k < 3; ++k) {
                    const float v = l.points[p * l.stride + size_t(k)];
                    if (!std::isfinite(v)) fail("%s.points: point %zu is not finite", field.c_str(), p);
                    rl.xyz.push_back(v);
                }
            copy_finite(rl.sensor_to_world, l.sensor_to_world, field + ".sensor_to_world");
            rl.present = true;
            r.lidar.push_back(std::move(rl));
        }
    }
    return r;
}

} // namespace dd
