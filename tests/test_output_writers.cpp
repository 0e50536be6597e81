// dd-run's per-view and per-clip output files: the upstream saver's encodings (pipeline.md §10),
// the Spectral colour map, .npy, S_pix colours, PLY point clouds.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "gguf_test_util.h"
#include "pipeline/image_io.h"
#include "pipeline/lidar_io.h"
#include "pipeline/output_writers.h"
#include "tensor/error.h"

using namespace dd;
using ddtest::TempDir;

namespace {

using Rgb = std::array<uint8_t, 3>;

Rgb lut8(int i) {  // Spectral LUT entry i as the saver's uint8: int(value·255)
    const auto& c = spectral_lut()[size_t(i)];
    return {uint8_t(c[0] * 255.0), uint8_t(c[1] * 255.0), uint8_t(c[2] * 255.0)};
}

Rgb pixel(const std::vector<uint8_t>& rgb, size_t i) { return {rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]}; }

struct PlyPoint {
    float x, y, z;
    uint8_t r, g, b;
};

std::vector<PlyPoint> read_ply(const std::string& path, size_t* declared) {
    const std::vector<uint8_t> bytes = ddtest::read_bytes(path);
    const std::string text(bytes.begin(), bytes.end());
    const size_t end = text.find("end_header\n");
    REQUIRE(end != std::string::npos);
    REQUIRE(text.rfind("ply\nformat binary_little_endian 1.0\n", 0) == 0);
    const size_t at = text.find("element vertex ");
    *declared = std::stoul(text.substr(at + 15));
    std::vector<PlyPoint> pts;
    for (size_t p = end + 11; p + 15 <= bytes.size(); p += 15) {
        PlyPoint q;
        std::memcpy(&q.x, &bytes[p], 4), std::memcpy(&q.y, &bytes[p + 4], 4), std::memcpy(&q.z, &bytes[p + 8], 4);
        q.r = bytes[p + 12], q.g = bytes[p + 13], q.b = bytes[p + 14];
        pts.push_back(q);
    }
    CHECK((bytes.size() - end - 11) % 15 == 0);
    return pts;
}

} // namespace

TEST_CASE("outputs: uint16 encodings are upstream's float32 clip-and-truncate") {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const float depth[] = {2.29f, 1.234f, 0.005f, -1.0f, 700.0f, 655.35f, 655.33f, nan, INFINITY};
    // float32 products: 2.29f·100 = 229.0 exactly (in double it would be 228.99999618 → 228);
    // 1.234·100 = 123.39999 → 123; 0.5 → 0; negative → 0; 70000 → 65534; 65534.996 → 65534;
    // 65533.0 → 65533; NaN → 0; inf → 65534.
    const std::vector<uint16_t> want = {229, 123, 0, 0, 65534, 65534, 65533, 0, 65534};
    CHECK(encode_scaled_u16(depth, 9, kDepthPngScale) == want);
    const float conf[] = {0.5f, 1.0f / 3.0f, 0.99999f, 1.5f};
    // 30000; 20000.0 (float32 1/3 · 60000 rounds to 20000); 59999.4 → 59999; 90000 → 65534.
    CHECK(encode_scaled_u16(conf, 4, kConfidencePngScale) == std::vector<uint16_t>{30000, 20000, 59999, 65534});
    const float s[] = {1.0f, 0.8765f, 65.6f};
    CHECK(encode_scaled_u16(s, 3, kPixScalePngScale) == std::vector<uint16_t>{1000, 876, 65534});
}

TEST_CASE("outputs: the Spectral LUT is matplotlib's") {
    const auto& lut = spectral_lut();
    // End points are the first / last ColorBrewer anchors #9e0142 and #5e4fa2.
    CHECK(lut[0][0] == 158 / 255.0);
    CHECK(lut[0][1] == 1 / 255.0);
    CHECK(lut[255][2] == 162 / 255.0);
    // Entry 128 (cm(0.5)): anchors at 25.5·k, so 128 lies 0.5/25.5 = 1/51 of the way from
    // anchor 5 (#ffffbf) to anchor 6 (#e6f598): r = 1 + (230/255 − 1)/51 = 0.998077662437524,
    // g = 1 + (245/255 − 1)/51 = 0.99923106497501, b = 191/255 + (152 − 191)/255/51 = 0.7460207612456747
    // (matplotlib's Spectral(0.5) = (0.998077662437524, 0.9992310649750096, 0.7460207612456747)).
    CHECK(lut[128][0] == doctest::Approx(0.998077662437524).epsilon(1e-15));
    CHECK(lut[128][1] == doctest::Approx(0.9992310649750096).epsilon(1e-15));
    CHECK(lut[128][2] == doctest::Approx(0.7460207612456747).epsilon(1e-15));
    // Entry 51 sits exactly on anchor 2 (51 = 2·25.5): #f46d43.
    CHECK(lut8(51) == Rgb{244, 109, 67});
    // Lookups: x·256 truncated, 1.0 → 255, out of range clamps, NaN is black.
    CHECK(spectral_rgb8(0.0f) == Rgb{158, 1, 66});
    CHECK(spectral_rgb8(1.0f) == Rgb{94, 79, 162});
    CHECK(spectral_rgb8(0.5f) == Rgb{254, 254, 190});  // 254.51, 254.80, 190.23 truncated
    CHECK(spectral_rgb8(0.00390625f) == lut8(1));
    CHECK(spectral_rgb8(0.0039f) == lut8(0));
    CHECK(spectral_rgb8(-3.0f) == lut8(0));
    CHECK(spectral_rgb8(std::numeric_limits<float>::quiet_NaN()) == Rgb{0, 0, 0});
}

TEST_CASE("outputs: depth_vis follows visualize_depth (inverse depth, 2/98 percentiles, 1 − t)") {
    // 21 pixels: one invalid (0) and depths 1..20. Valid inverse depths 1/20 … 1/1 sorted:
    // percentile 2: index 19·0.02 = 0.38 → lo = 1/20 + 0.38·(1/19 − 1/20) = 0.051;
    // percentile 98: index 18.62 → γ = 0.62 ≥ 0.5 → hi = 1 − (1 − 1/2)·0.38 = 0.81; hi − lo = 0.759.
    std::vector<float> depth(21);
    for (int i = 1; i <= 20; ++i) depth[size_t(i)] = float(i);
    const std::vector<uint8_t> rgb = depth_vis_rgb(depth.data(), depth.size());
    CHECK(pixel(rgb, 1) == lut8(0));     // 1 m: inv 1 → t = 1 → colour at 0 (dark red, near)
    CHECK(pixel(rgb, 20) == lut8(255));  // 20 m: inv 0.05 < lo → t = 0 → colour at 1 (far)
    CHECK(pixel(rgb, 0) == lut8(255));   // invalid keeps 0 → t = 0, like the farthest
    // 2 m: t = (0.5 − 0.051)/0.759 = 0.59157 → 1 − t = 0.40843 → ·256 = 104.56 → entry 104.
    CHECK(pixel(rgb, 2) == lut8(104));
    // 4 m: t = (0.25 − 0.051)/0.759 = 0.26219 → 0.73781·256 = 188.88 → entry 188.
    CHECK(pixel(rgb, 4) == lut8(188));
    // 10 m: t = (0.1 − 0.051)/0.759 = 0.064559 → 0.93544·256 = 239.47 → entry 239.
    CHECK(pixel(rgb, 10) == lut8(239));

    // ≤ 10 valid pixels: lo = hi = 0, widened to ±1e-6; valid inverse depths saturate at t = 1,
    // the zeros land exactly on t = 0.5 → entry 128.
    const float few[] = {0, 1, 2, 0, 4};
    const std::vector<uint8_t> f = depth_vis_rgb(few, 5);
    CHECK(pixel(f, 1) == lut8(0));
    CHECK(pixel(f, 4) == lut8(0));
    CHECK(pixel(f, 0) == lut8(128));
    CHECK(pixel(f, 3) == Rgb{254, 254, 190});
}

TEST_CASE("outputs: S_pix colours are grey at 1, blue below, red above") {
    const float s[] = {1.0f, 2.0f, 0.5f, 8.0f, std::sqrt(2.0f), 0.0f, -1.0f, std::numeric_limits<float>::quiet_NaN()};
    const std::vector<uint8_t> c = pix_scale_vis_rgb(s, 8);
    CHECK(pixel(c, 0) == Rgb{128, 128, 128});
    CHECK(pixel(c, 1) == Rgb{178, 24, 43});   // max_ratio 2: fully red
    CHECK(pixel(c, 2) == Rgb{33, 102, 172});  // 1/2: fully blue
    CHECK(pixel(c, 3) == Rgb{178, 24, 43});   // beyond the range: clamped
    CHECK(pixel(c, 4) == Rgb{153, 76, 86});   // half way: 128 + 0.5·(178 − 128) = 153, 76, 85.5 → 86
    CHECK(pixel(c, 5) == Rgb{0, 0, 0});
    CHECK(pixel(c, 6) == Rgb{0, 0, 0});
    CHECK(pixel(c, 7) == Rgb{0, 0, 0});
}

TEST_CASE("outputs: .npy is a valid NPY 1.0 float32 file") {
    TempDir dir;
    const float v[6] = {0.5f, 1, 2, 3, 4, 1e-3f};
    const std::vector<uint8_t> b = encode_npy_f32(v, {2, 3});
    REQUIRE(b.size() > 10);
    CHECK(std::memcmp(b.data(), "\x93NUMPY\x01\x00", 8) == 0);
    const size_t header_len = b[8] | size_t(b[9]) << 8;
    CHECK((10 + header_len) % 64 == 0);  // data aligned as numpy writes it
    const std::string header(b.begin() + 10, b.begin() + 10 + long(header_len));
    CHECK(header.rfind("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", 0) == 0);
    CHECK(header.back() == '\n');
    CHECK(b.size() == 10 + header_len + 24);
    // Decoded by the pipeline's independent .npy reader.
    const std::string path = dir.file("d/x.npy");
    write_npy_f32(path, v, {2, 3});
    const DepthMap m = read_depth_map(path, DepthFormat::Npy, 1.0f);
    CHECK(m.width == 3);
    CHECK(m.height == 2);
    CHECK(m.depth == std::vector<float>(v, v + 6));
    const std::vector<uint8_t> one_d = encode_npy_f32(v, {6});  // 1-D shape "(6,)"
    CHECK((one_d.size() - 24) % 64 == 0);
    CHECK(std::string(one_d.begin(), one_d.end()).find("'shape': (6,), }") != std::string::npos);
}

TEST_CASE("outputs: write_view_outputs writes the upstream layout") {
    TempDir dir;
    const int w = 4, h = 3;
    std::vector<float> depth(12), s(12, 1.0f), conf(12, 0.25f);
    std::vector<uint8_t> sky(12, 0);
    for (int i = 0; i < 12; ++i) depth[size_t(i)] = 1.5f + float(i);
    sky[0] = 1;
    ViewMaps m;
    m.width = w, m.height = h, m.depth = depth.data(), m.sky_mask = sky.data(), m.pix_scale = s.data(), m.confidence = conf.data();
    const ViewFiles f = write_view_outputs(dir.file("out"), "CAM_FRONT/frame0", m);
    CHECK(f.depth_png == "depth/CAM_FRONT/frame0.png");
    CHECK(f.depth_npy == "depth/CAM_FRONT/frame0.npy");
    CHECK(f.depth_vis == "depth_vis/CAM_FRONT/frame0.png");
    CHECK(f.sky_mask == "sky_mask/CAM_FRONT/frame0.png");
    CHECK(f.pix_scale == "pix_scale/CAM_FRONT/frame0.png");
    CHECK(f.pix_scale_vis == "pix_scale_vis/CAM_FRONT/frame0.png");
    CHECK(f.confidence == "confidence/CAM_FRONT/frame0.png");
    const std::string out = dir.file("out") + "/";
    const Image16 d = load_png_gray16(out + f.depth_png);
    CHECK(d.width == 4);
    CHECK(d.pixels[0] == 150);
    CHECK(d.pixels[11] == 1250);
    CHECK(load_png_gray16(out + f.pix_scale).pixels[5] == 1000);
    CHECK(load_png_gray16(out + f.confidence).pixels[7] == 15000);
    const Image8 sk = load_image_rgb8(out + f.sky_mask);  // grey decodes to r = g = b
    CHECK(sk.rgb[0] == 255);
    CHECK(sk.rgb[3] == 0);
    const Image8 vis = load_image_rgb8(out + f.depth_vis);
    CHECK(vis.rgb == depth_vis_rgb(depth.data(), 12));
    CHECK(read_depth_map(out + f.depth_npy, DepthFormat::Npy, 1.0f).depth == depth);
    CHECK(!std::filesystem::exists(out + f.depth_png + ".tmp"));

    ViewMaps only_depth;
    only_depth.width = w, only_depth.height = h, only_depth.depth = depth.data();
    const ViewFiles g = write_view_outputs(dir.file("out2"), "v", only_depth);
    CHECK(g.sky_mask.empty());
    CHECK(g.pix_scale.empty());
    CHECK(!std::filesystem::exists(dir.file("out2/pix_scale")));
}

TEST_CASE("outputs: the point cloud unprojects pixel centres with K and the absolute w2c") {
    TempDir dir;
    // 4x2 image, K = [2 0 2; 0 2 1; 0 0 1]; w2c = [R | t], R = 90° about z, t = (1, 2, 3).
    // Pixel (0, 0), z = 4: centre (0.5, 0.5) → X_cam = ((0.5 − 2)/2·4, (0.5 − 1)/2·4, 4) = (−3, −1, 4);
    // X_world = Rᵀ(X_cam − t) = Rᵀ(−4, −3, 1) = (−3, 4, 1) with Rᵀ = [0 1 0; −1 0 0; 0 0 1].
    std::vector<float> depth = {4, 0, 1, 1, -2, 1, 1, 1};  // (1, 0) no depth, (0, 1) negative
    std::vector<uint8_t> rgb(24);
    for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = uint8_t(10 * i);
    std::vector<uint8_t> sky(8, 0);
    sky[7] = 1;
    CloudView v;
    v.width = 4, v.height = 2, v.depth = depth.data(), v.rgb = rgb.data(), v.sky_mask = sky.data();
    v.K = {2, 0, 2, 0, 2, 1, 0, 0, 1};
    v.w2c = {0, -1, 0, 1, 1, 0, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1};
    const std::string path = dir.file("clip/points.ply");
    CHECK(write_depth_point_cloud_ply(path, {v, v}) == 10);  // 8 − zero − negative − sky = 5 per view
    size_t declared = 0;
    const std::vector<PlyPoint> pts = read_ply(path, &declared);
    CHECK(declared == 10);
    REQUIRE(pts.size() == 10);
    CHECK(pts[0].x == doctest::Approx(-3));
    CHECK(pts[0].y == doctest::Approx(4));
    CHECK(pts[0].z == doctest::Approx(1));
    CHECK(pts[0].r == 0);
    CHECK(pts[0].b == 20);
    // Pixel (2, 0), z = 1: X_cam = (0.25, −0.25, 1) → X_cam − t = (−0.75, −2.25, −2) → (−2.25, 0.75, −2).
    CHECK(pts[1].x == doctest::Approx(-2.25));
    CHECK(pts[1].y == doctest::Approx(0.75));
    CHECK(pts[1].z == doctest::Approx(-2));
    CHECK(pts[1].r == 60);

    // Without an image the points are coloured by depth.
    v.rgb = nullptr;
    write_depth_point_cloud_ply(path, {v});
    const std::vector<PlyPoint> grey = read_ply(path, &declared);
    CHECK(declared == 5);
    CHECK(Rgb{grey[0].r, grey[0].g, grey[0].b} == distance_color(4.0f));

    // Singular pose → error naming the file and view; no output left.
    v.w2c = {};
    CHECK_THROWS_WITH_AS(write_depth_point_cloud_ply(dir.file("bad.ply"), {v}), doctest::Contains("bad.ply: view 0"), Error);
    CHECK(!std::filesystem::exists(dir.file("bad.ply")));
    CHECK(!std::filesystem::exists(dir.file("bad.ply.tmp")));
}

TEST_CASE("outputs: the LiDAR PLY puts every sweep in world coordinates") {
    TempDir dir;
    const float a[] = {1, 0, 0, 0, 3, 4, NAN, 0, 0};
    const float b[] = {0, 0, 80};
    LidarSweep s1{a, 3, {1, 0, 0, 10, 0, 1, 0, 20, 0, 0, 1, 30, 0, 0, 0, 1}};
    LidarSweep s2{b, 1, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}};
    const std::string path = dir.file("lidar.ply");
    CHECK(write_lidar_ply(path, {s1, s2}) == 3);  // the NaN point is dropped
    size_t declared = 0;
    const std::vector<PlyPoint> pts = read_ply(path, &declared);
    REQUIRE(pts.size() == 3);
    CHECK(pts[0].x == 11);
    CHECK(pts[0].y == 20);
    CHECK(pts[1].y == 23);
    CHECK(pts[1].z == 34);
    CHECK(Rgb{pts[1].r, pts[1].g, pts[1].b} == distance_color(5.0f));  // range |(0, 3, 4)| = 5
    CHECK(Rgb{pts[2].r, pts[2].g, pts[2].b} == spectral_rgb8(1.0f));   // 80 m: the far end
}
