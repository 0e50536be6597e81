// Preprocessing (pipeline.md §2–5): normalisation and extrinsics against the drivingdepth-tiny
// fixture, LiDAR projection and the sparse-depth resize rule on cases with known answers, and the
// whole RawClip → ClipData step including its errors.
#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "pipeline/preprocess.h"
#include "tensor/error.h"
#include "tensor/safetensors.h"
#include "test_util.h"

using namespace dd;

namespace {

const std::array<float, 3> kMean = {0.485f, 0.456f, 0.406f}, kStd = {0.229f, 0.224f, 0.225f};

Mat4 translation(float x, float y, float z) {
    Mat4 m{};
    m[0] = m[5] = m[10] = m[15] = 1;
    m[3] = x, m[7] = y, m[11] = z;
    return m;
}

// Rotation about the y axis (camera yaw) by a radians, then translation t.
Mat4 yaw_pose(float a, float x, float y, float z) {
    Mat4 m = translation(x, y, z);
    m[0] = std::cos(a), m[2] = std::sin(a), m[8] = -std::sin(a), m[10] = std::cos(a);
    return m;
}

std::array<float, 9> pinhole(float f, float cx, float cy) { return {f, 0, cx, 0, f, cy, 0, 0, 1}; }

RawView view(int w, int h, const std::array<float, 9>& K, const Mat4& pose, const std::string& name,
             unsigned char fill = 100) {
    RawView v;
    v.width = w;
    v.height = h;
    v.rgb.assign(size_t(w) * h * 3, fill);
    v.K = K;
    v.pose = pose;
    v.name = name;
    return v;
}

} // namespace

TEST_CASE("preprocess: clip normalisation reproduces the fixture (origin_extrinsics_w2c -> extrinsics_w2c)") {
    auto in = SafetensorsFile::open(ddtest::data_dir() + "/drivingdepth-tiny/inputs.safetensors");
    const std::vector<float> abs = in->to_floats("origin_extrinsics_w2c"), want = in->to_floats("extrinsics_w2c");
    REQUIRE(abs.size() == 12 * 16);
    const std::vector<float> got = normalize_extrinsics(abs, 12);
    double err = 0;
    for (size_t i = 0; i < got.size(); ++i) err = std::fmax(err, std::fabs(got[i] - want[i]));
    CHECK(err < 2e-6);
}

TEST_CASE("preprocess: image normalisation reproduces the fixture (image_u8 -> image)") {
    auto in = SafetensorsFile::open(ddtest::data_dir() + "/drivingdepth-tiny/inputs.safetensors");
    const std::vector<float> u8 = in->to_floats("image_u8"), want = in->to_floats("image");
    const int S = 12, H = 42, W = 70;
    std::vector<unsigned char> rgb(u8.size());
    for (size_t i = 0; i < u8.size(); ++i) rgb[i] = (unsigned char)u8[i];
    std::vector<float> got(want.size());
    for (int s = 0; s < S; ++s)
        normalize_image(rgb.data() + size_t(s) * H * W * 3, W, H, kMean, kStd, got.data() + size_t(s) * 3 * H * W);
    double err = 0;
    for (size_t i = 0; i < got.size(); ++i) err = std::fmax(err, std::fabs(got[i] - want[i]));
    CHECK(err == 0.0);
}

TEST_CASE("preprocess: lower median of the camera distances (torch.median), floor 0.1") {
    // Identity rotations, centres at x = 0, 1, 3, 10 → w2c translation −x. Distances 0, 1, 3, 10:
    // the lower median is 1 (the mean of the middle two would be 2).
    std::vector<float> w2c;
    for (float x : {0.f, 1.f, 3.f, 10.f}) {
        const Mat4 m = translation(-x, 0, 0);
        w2c.insert(w2c.end(), m.begin(), m.end());
    }
    std::vector<float> n = normalize_extrinsics(w2c, 4);
    CHECK(n[3] == 0.0f);
    CHECK(n[16 + 3] == -1.0f);
    CHECK(n[32 + 3] == -3.0f);
    CHECK(n[48 + 3] == -10.0f);
    // Translated world: image 0 at x = 5 → everything re-expressed relative to it.
    w2c.clear();
    for (float x : {5.f, 7.f, 9.f}) {
        const Mat4 m = translation(-x, 0, 0);
        w2c.insert(w2c.end(), m.begin(), m.end());
    }
    n = normalize_extrinsics(w2c, 3);  // distances 0, 2, 4 → median 2
    CHECK(n[3] == 0.0f);
    CHECK(n[16 + 3] == -1.0f);
    CHECK(n[32 + 3] == -2.0f);
    // Median below 0.1 → 0.1: distances 0, 0.02, 0.5 → median 0.02 → m = 0.1.
    w2c.clear();
    for (float x : {0.f, 0.02f, 0.5f}) {
        const Mat4 m = translation(-x, 0, 0);
        w2c.insert(w2c.end(), m.begin(), m.end());
    }
    n = normalize_extrinsics(w2c, 3);
    CHECK(n[16 + 3] == doctest::Approx(-0.2));
    CHECK(n[32 + 3] == doctest::Approx(-5.0));
}

TEST_CASE("preprocess: projection with known answers") {
    const int W = 70, H = 42;
    const std::array<float, 9> K = pinhole(100, 35, 21);
    const Mat4d I = identity4d();
    std::vector<float> depth(size_t(W) * H, 0.f);
    auto at = [&](int u, int v) { return depth[size_t(v) * W + u]; };

    SUBCASE("straight ahead lands at (cx, cy) with its z") {
        const std::vector<float> p = {0, 0, 5};
        CHECK(project_points(p.data(), 1, I, K, W, H, 0.1f, 80.f, depth.data()) == 1);
        CHECK(at(35, 21) == 5.0f);
    }
    SUBCASE("two points on one pixel keep the nearer, in either order") {
        const std::vector<float> p = {0, 0, 7, 0, 0, 5, 0.001f, 0.001f, 6};
        project_points(p.data(), 3, I, K, W, H, 0.1f, 80.f, depth.data());
        CHECK(at(35, 21) == 5.0f);
    }
    SUBCASE("z = 0.1 and z = 80 exactly are dropped, just inside kept") {
        const float just_below = std::nextafter(80.f, 0.f), just_above = std::nextafter(0.1f, 1.f);
        const std::vector<float> p = {0, 0, 0.1f, 0, 0, 80.f, 10, 0, just_below, 0, 0, just_above};
        CHECK(project_points(p.data(), 4, I, K, W, H, 0.1f, 80.f, depth.data()) == 2);
        CHECK(at(35, 21) == just_above);
        CHECK(at(47, 21) == just_below);  // u = 35 + 1000/80 = 47.5
    }
    SUBCASE("pixel index truncates toward zero: u in (−1, 0) is column 0, u = −1 and u = W are out") {
        // u = 100·x/z + 35: (−3.55, 10) → u = −0.5; (−9, 25) → u = −1 exactly; (3.5, 10) → u = 70.
        const std::vector<float> p = {-3.55f, 0, 10, -9, 1, 25, 3.5f, 2, 10, 3.49f, -2.15f, 10};
        CHECK(project_points(p.data(), 4, I, K, W, H, 0.1f, 80.f, depth.data()) == 2);
        CHECK(at(0, 21) == 10.0f);
        CHECK(at(69, 0) == 10.0f);  // u = 69.9, v = −0.5 → row 0
        CHECK(at(0, 22) == 0.0f);
    }
    SUBCASE("behind the camera is dropped; transform applied") {
        const std::vector<float> p = {0, 0, -5};
        Mat4d flip = identity4d();
        CHECK(project_points(p.data(), 1, I, K, W, H, 0.1f, 80.f, depth.data()) == 0);
        flip[10] = -1;  // z → −z
        flip[3] = 0.2f;  // x + 0.2 → u = 35 + 100·0.2/5 = 39
        CHECK(project_points(p.data(), 1, flip, K, W, H, 0.1f, 80.f, depth.data()) == 1);
        CHECK(at(39, 21) == 5.0f);
    }
}

TEST_CASE("preprocess: sparse depth map resize rule (pixel centre, nearest wins)") {
    // 4x2 → 2x1: target (0,0) gets source columns 0, 1 (centres 0.5, 1.5 → 0.25, 0.75), rows 0, 1.
    const std::vector<float> src = {0, 9, 4, 0,   //
                                    7, 0, 0, 90};  // 90 ≥ max: dropped
    std::vector<float> dst(2);
    resize_sparse_depth(src.data(), 4, 2, dst.data(), 2, 1, 0.1f, 80.f);
    CHECK(dst == std::vector<float>{7, 4});
    // 2x1 → 4x2: no invented returns; pixel (x, 0) goes to (⌊(x + ½)·2⌋, ⌊½·2⌋) = (1 or 3, 1).
    const std::vector<float> small = {3, 0.05f};
    std::vector<float> big(8);
    resize_sparse_depth(small.data(), 2, 1, big.data(), 4, 2, 0.1f, 80.f);
    CHECK(big == std::vector<float>{0, 0, 0, 0, 0, 3, 0, 0});
}

TEST_CASE("preprocess: K scaled per axis, no half-pixel shift") {
    const auto K = scale_intrinsics({1266.4f, 0, 816.3f, 0, 1266.4f, 491.5f, 0, 0, 1}, 1600, 900, 504, 280);
    CHECK(K[0] == 1266.4f * (504.f / 1600.f));
    CHECK(K[2] == 816.3f * (504.f / 1600.f));
    CHECK(K[4] == 1266.4f * (280.f / 900.f));
    CHECK(K[5] == 491.5f * (280.f / 900.f));
    CHECK(K[8] == 1.0f);
}

TEST_CASE("preprocess_clip: a 2 x 2 clip end to end") {
    const int w = 8, h = 6, W = 4, H = 3;
    RawClip clip;
    clip.frames = 2;
    clip.views = 2;
    clip.camera_names = {"A", "B"};
    const std::array<float, 9> K = pinhole(8, 4, 3);
    for (int t = 0; t < 2; ++t)
        for (int v = 0; v < 2; ++v) {
            RawView rv = view(w, h, K, yaw_pose(v * 0.5f, float(t), 0, 0), std::string(v ? "B" : "A") + std::to_string(t),
                              (unsigned char)(50 * (t * 2 + v)));
            clip.images.push_back(rv);
        }
    // Camera B of frame 1 is given world→camera instead.
    clip.images[3].pose = rigid_inverse(clip.images[3].pose);
    clip.images[3].convention = PoseConvention::WorldToCam;
    clip.lidar.resize(2);
    for (int t = 0; t < 2; ++t) {
        clip.lidar[t].present = true;
        clip.lidar[t].sensor_to_world = translation(float(t), 0, 0);  // the sensor rides with camera A
        clip.lidar[t].xyz = {0, 0, 4, 0, 0, 2, 100, 0, 1};
    }

    const ClipData d = preprocess_clip(clip, W, H, kMean, kStd, 0.1f, 80.f);
    CHECK(d.T == 2);
    CHECK(d.V == 2);
    CHECK(d.S() == 4);
    REQUIRE(d.images.size() == size_t(4 * 3 * H * W));
    CHECK(d.rgb8[3 * H * W * 3] == 150);  // image 3 constant 150
    CHECK(d.images[0] == doctest::Approx((0 / 255.f - kMean[0]) / kStd[0]));
    CHECK(d.K[0] == 4.0f);  // fx 8 × 4/8
    CHECK(d.K[4] == 4.0f);  // fy 8 × 3/6
    CHECK(d.K[2] == 2.0f);
    CHECK(d.K[5] == 1.5f);
    // w2c of frame 1 camera A: translation −1 in x; and image 3 (given as w2c) kept as given.
    CHECK(d.w2c_absolute[2 * 16 + 3] == doctest::Approx(-1.0));
    for (int i = 0; i < 16; ++i) CHECK(d.w2c_absolute[3 * 16 + i] == clip.images[3].pose[i]);
    // Normalised: image 0 identity; centre distances sorted 0, 0, 1, 1 → lower median 0 → m = 0.1,
    // translations × 10.
    CHECK(d.w2c[0] == doctest::Approx(1.0));
    CHECK(d.w2c[2 * 16 + 3] == doctest::Approx(-10.0));
    // LiDAR: the points on camera A's axis land at (cx, cy) = (2, 1.5) → pixel (2, 1), nearest 2.
    REQUIRE(d.has_lidar());
    CHECK(d.sparse_depth[size_t(0) * H * W + 1 * W + 2] == 2.0f);
    CHECK(d.sparse_depth[size_t(2) * H * W + 1 * W + 2] == 2.0f);

    SUBCASE("sensor_to_camera overrides w2c · sensor_to_world") {
        RawClip c = clip;
        for (auto& l : c.lidar) l.sensor_to_camera = {translation(0, 0, 1), translation(0, 0, 1)};
        const ClipData e = preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f);
        CHECK(e.sparse_depth[size_t(1) * H * W + 1 * W + 2] == 3.0f);  // z 2 + 1, in camera B too
    }
    SUBCASE("per-view depth maps when the frame has no point cloud") {
        RawClip c = clip;
        c.lidar.clear();
        for (auto& v : c.images) v.sparse_depth.assign(size_t(w) * h, 0.f);
        c.images[0].sparse_depth[5 * w + 7] = 12.f;  // bottom-right pixel → target (3, 2)
        c.images[2].sparse_depth[0] = 30.f;
        const ClipData e = preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f);
        CHECK(e.sparse_depth[2 * W + 3] == 12.f);
        CHECK(e.sparse_depth[size_t(2) * H * W] == 30.f);
    }
    SUBCASE("no LiDAR at all") {
        RawClip c = clip;
        c.lidar.clear();
        CHECK_FALSE(preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f).has_lidar());
    }
    SUBCASE("errors") {
        RawClip c = clip;
        c.images[1].K[4] = NAN;
        CHECK_THROWS_WITH(preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f),
                          "image 1 (frame 0, view 1, B0): K: element [1][1] is not finite");
        c = clip;
        c.images[2].pose[3] = INFINITY;
        CHECK_THROWS_WITH(preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f),
                          "image 2 (frame 1, view 0, A1): pose: element [0][3] is not finite");
        c = clip;
        c.images[2].pose[12] = 1;
        CHECK_THROWS_WITH(preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f),
                          "image 2 (frame 1, view 0, A1): pose: the last row must be 0 0 0 1, got 1 0 0 1");
        c = clip;
        c.images[0].pose[0] = 2;
        CHECK_THROWS_WITH(preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f),
                          "image 0 (frame 0, view 0, A0): pose: the rotation part is not orthonormal (max |RᵀR − I| = 3)");
        c = clip;
        c.lidar[1].xyz[4] = NAN;
        CHECK_THROWS_WITH(preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f), "frame 1: lidar point 1 is not finite");
        c = clip;
        c.lidar[1].present = false;
        CHECK_THROWS_WITH(preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f),
                          "frame 1: no LiDAR (neither a point cloud nor per-view sparse depth), but frame 0 has; give "
                          "LiDAR for every frame or for none");
        c = clip;
        c.lidar[1].xyz = {0, 0, -4};
        CHECK_THROWS_WITH(preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f),
                          "frame 1: none of the point cloud's 1 points lands in any view (0.1 < z < 80 m, inside the "
                          "4x3 image); the depth prompt needs at least one");
        c.lidar[1].xyz.clear();
        CHECK_THROWS_WITH(preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f),
                          "frame 1: the LiDAR point cloud holds no points; the depth prompt needs at least one");
        c = clip;
        c.images[0].rgb.pop_back();
        CHECK_THROWS_WITH(preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f),
                          "image 0 (frame 0, view 0, A0): rgb: expected 8x6x3 bytes, got 143");
        c = clip;
        c.images[1].sparse_depth.assign(3, 1.f);
        CHECK_THROWS_WITH(preprocess_clip(c, W, H, kMean, kStd, 0.1f, 80.f),
                          "image 1 (frame 0, view 1, B0): sparse_depth: expected 8x6 values (the image size), got 3");
    }
}
