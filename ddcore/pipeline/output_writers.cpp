#include "pipeline/output_writers.h"

#include <cmath>

#include "tensor/error.h"

namespace dd {

namespace {

size_t pixels(const std::string& path, const void* data, int width, int height) {
    if (!data) fail("%s: no data to write", path.c_str());
    if (width <= 0 || height <= 0) fail("%s: bad image size %dx%d", path.c_str(), width, height);
    return size_t(width) * size_t(height);
}

void write_scaled(const std::string& path, const float* v, int width, int height, float scale) {
    const std::vector<uint16_t> u = encode_scaled_u16(v, pixels(path, v, width, height), scale);
    write_png_gray16(path, u.data(), width, height);
}

std::string join(const std::string& dir, const std::string& rel) {
    return dir.empty() || dir.back() == '/' ? dir + rel : dir + "/" + rel;
}

} // namespace

std::vector<uint16_t> encode_scaled_u16(const float* values, size_t n, float scale) {
    std::vector<uint16_t> out(n);
    for (size_t i = 0; i < n; ++i) {
        const float v = values[i] * scale;  // float32 product, as numpy float32 · Python float
        out[i] = std::isnan(v) ? 0 : uint16_t(std::min(std::max(v, 0.0f), 65534.0f));
    }
    return out;
}

void write_depth_png(const std::string& path, const float* depth, int width, int height) {
    write_scaled(path, depth, width, height, kDepthPngScale);
}

void write_depth_npy(const std::string& path, const float* depth, int width, int height) {
    pixels(path, depth, width, height);
    write_npy_f32(path, depth, {height, width});
}

void write_depth_vis_png(const std::string& path, const float* depth, int width, int height) {
    const std::vector<uint8_t> rgb = depth_vis_rgb(depth, pixels(path, depth, width, height));
    write_png_rgb8(path, rgb.data(), width, height);
}

void write_sky_mask_png(const std::string& path, const uint8_t* sky, int width, int height) {
    const size_t n = pixels(path, sky, width, height);
    std::vector<uint8_t> m(n);
    for (size_t i = 0; i < n; ++i) m[i] = sky[i] ? 255 : 0;
    write_png_gray8(path, m.data(), width, height);
}

void write_pix_scale_png(const std::string& path, const float* s, int width, int height) {
    write_scaled(path, s, width, height, kPixScalePngScale);
}

void write_pix_scale_vis_png(const std::string& path, const float* s, int width, int height) {
    const std::vector<uint8_t> rgb = pix_scale_vis_rgb(s, pixels(path, s, width, height));
    write_png_rgb8(path, rgb.data(), width, height);
}

void write_confidence_png(const std::string& path, const float* c, int width, int height) {
    write_scaled(path, c, width, height, kConfidencePngScale);
}

ViewFiles write_view_outputs(const std::string& out_dir, const std::string& stem, const ViewMaps& m) {
    if (stem.empty()) fail("%s: empty view name for the outputs", out_dir.c_str());
    if (!m.depth) fail("%s: view %s has no depth to write", out_dir.c_str(), stem.c_str());
    ViewFiles f;
    f.depth_png = "depth/" + stem + ".png";
    f.depth_npy = "depth/" + stem + ".npy";
    f.depth_vis = "depth_vis/" + stem + ".png";
    write_depth_png(join(out_dir, f.depth_png), m.depth, m.width, m.height);
    write_depth_npy(join(out_dir, f.depth_npy), m.depth, m.width, m.height);
    write_depth_vis_png(join(out_dir, f.depth_vis), m.depth, m.width, m.height);
    if (m.sky_mask) {
        f.sky_mask = "sky_mask/" + stem + ".png";
        write_sky_mask_png(join(out_dir, f.sky_mask), m.sky_mask, m.width, m.height);
    }
    if (m.pix_scale) {
        f.pix_scale = "pix_scale/" + stem + ".png";
        f.pix_scale_vis = "pix_scale_vis/" + stem + ".png";
        write_pix_scale_png(join(out_dir, f.pix_scale), m.pix_scale, m.width, m.height);
        write_pix_scale_vis_png(join(out_dir, f.pix_scale_vis), m.pix_scale, m.width, m.height);
    }
    if (m.confidence) {
        f.confidence = "confidence/" + stem + ".png";
        write_confidence_png(join(out_dir, f.confidence), m.confidence, m.width, m.height);
    }
    return f;
}

} // namespace dd
