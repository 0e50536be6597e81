// Point-cloud and depth-map readers: every format, and the exact message for each kind of bad file.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "image_test_util.h"
#include "pipeline/lidar_io.h"
#include "tensor/error.h"

using namespace dd;

namespace {

std::vector<uint8_t> floats_bytes(const std::vector<float>& v) {
    std::vector<uint8_t> b(v.size() * 4);
    std::memcpy(b.data(), v.data(), b.size());
    return b;
}

std::vector<float> parse(const std::string& s, PointFormat f, const std::string& name = "p.ply") {
    return parse_points(reinterpret_cast<const uint8_t*>(s.data()), s.size(), f, name);
}

template <class T> void append(std::string& s, T v, bool big = false) {
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    if (big)
        for (size_t k = 0; k < sizeof(T) / 2; ++k) std::swap(b[k], b[sizeof(T) - 1 - k]);
    s.append(b, sizeof(T));
}

} // namespace

TEST_CASE("nuScenes .pcd.bin and KITTI .bin: x y z of each record") {
    ddtest::TempDir dir("dd-lidar");
    ddtest::write_bytes(dir / "a.pcd.bin", floats_bytes({1, 2, 3, 9, 31, -4, 5.5f, 6, 0, 2}));
    CHECK(read_points(dir / "a.pcd.bin", PointFormat::NuscenesPcdBin) == std::vector<float>{1, 2, 3, -4, 5.5f, 6});
    ddtest::write_bytes(dir / "k.bin", floats_bytes({1, 2, 3, 0.5f, 7, 8, 9, 0}));
    CHECK(read_points(dir / "k.bin", PointFormat::KittiBin) == std::vector<float>{1, 2, 3, 7, 8, 9});
    ddtest::write_bytes(dir / "empty.bin", {});
    CHECK(read_points(dir / "empty.bin", PointFormat::KittiBin).empty());

    std::vector<uint8_t> bad = floats_bytes({1, 2, 3, 4, 5});
    bad.push_back(0);
    ddtest::write_bytes(dir / "bad.pcd.bin", bad);
    CHECK_THROWS_WITH(read_points(dir / "bad.pcd.bin", PointFormat::NuscenesPcdBin),
                      (dir / "bad.pcd.bin" +
                       ": size 21 bytes is not a multiple of the 20-byte nuscenes_pcd_bin record (5 float32 per point)")
                          .c_str());
    // A KITTI file read as nuScenes: 2 records of 16 bytes = 32, not a multiple of 20.
    CHECK_THROWS_WITH(read_points(dir / "k.bin", PointFormat::NuscenesPcdBin),
                      (dir / "k.bin" +
                       ": size 32 bytes is not a multiple of the 20-byte nuscenes_pcd_bin record (5 float32 per point)")
                          .c_str());
    ddtest::write_bytes(dir / "bad.bin", floats_bytes({1, 2, 3}));
    CHECK_THROWS_WITH(read_points(dir / "bad.bin", PointFormat::KittiBin),
                      (dir / "bad.bin" + ": size 12 bytes is not a multiple of the 16-byte kitti_bin record (4 float32 per point)")
                          .c_str());
    ddtest::write_bytes(dir / "nan.bin", floats_bytes({1, 2, 3, 0, 4, std::numeric_limits<float>::quiet_NaN(), 6, 0}));
    CHECK_THROWS_WITH(read_points(dir / "nan.bin", PointFormat::KittiBin),
                      (dir / "nan.bin" + ": point 1 has a non-finite y coordinate").c_str());
    CHECK_THROWS_WITH(read_points(dir / "none.bin", PointFormat::KittiBin),
                      ("cannot open \"" + (dir / "none.bin") + "\": No such file or directory").c_str());
}

TEST_CASE("PLY ascii: x y z among other properties, other elements skipped") {
    const std::string ply =
        "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\n"
        "element camera 1\nproperty float fx\n"
        "element vertex 2\nproperty uchar red\nproperty double z\nproperty float x\nproperty float y\n"
        "property list uchar int idx\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "500\n"
        "255 3.5 1 2 2 7 8\n"
        "0 -1e-3 +4 5.25 0\n"
        "3 0 1 1\n";
    CHECK(parse(ply, PointFormat::Ply) == std::vector<float>{1, 2, 3.5f, 4, 5.25f, -1e-3f});
    CHECK(parse("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
                PointFormat::Ply)
              .empty());
}

TEST_CASE("PLY binary little- and big-endian, float and double") {
    for (bool big : {false, true}) {
        CAPTURE(big);
        std::string s = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                        " 1.0\nelement meta 2\nproperty short a\n"
                        "element vertex 2\nproperty double x\nproperty double y\nproperty float z\n"
                        "property uchar red\nend_header\n";
        append<int16_t>(s, 1, big);
        append<int16_t>(s, 2, big);
        for (int i = 0; i < 2; ++i) {
            append<double>(s, 1.25 + i, big);
            append<double>(s, -2.0 - i, big);
            append<float>(s, 100.f * (i + 1), big);
            append<uint8_t>(s, 200, big);
        }
        CHECK(parse(s, PointFormat::Ply) == std::vector<float>{1.25f, -2, 100, 2.25f, -3, 200});
        s.pop_back();
        CHECK_THROWS_WITH(parse(s, PointFormat::Ply), "p.ply: PLY data is truncated");
    }
}

TEST_CASE("PLY: bad headers and bodies") {
    const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
    CHECK_THROWS_WITH(parse("plx\n", PointFormat::Ply), "p.ply: not a PLY file (first line is not \"ply\")");
    CHECK_THROWS_WITH(parse("ply\nformat ascii 1.0\nelement vertex 1\n" + xyz, PointFormat::Ply),
                      "p.ply: PLY header has no end_header");
    CHECK_THROWS_WITH(parse("ply\nelement vertex 1\n" + xyz + "end_header\n1 2 3\n", PointFormat::Ply),
                      "p.ply: PLY header has no format line");
    CHECK_THROWS_WITH(parse("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n",
                            PointFormat::Ply),
                      "p.ply: PLY vertex element has no x, y and z properties");
    CHECK_THROWS_WITH(parse("ply\nformat ascii 1.0\nelement face 1\nproperty uchar a\nend_header\n1\n", PointFormat::Ply),
                      "p.ply: PLY file has no vertex element");
    CHECK_THROWS_WITH(parse("ply\nformat ascii 1.0\nelement vertex 2\n" + xyz + "end_header\n1 2 3\n4 5\n", PointFormat::Ply),
                      "p.ply: PLY data is truncated (fewer values than the header declares)");
    CHECK_THROWS_WITH(parse("ply\nformat ascii 1.0\nelement vertex 1\n" + xyz + "end_header\n1 two 3\n", PointFormat::Ply),
                      "p.ply: PLY value \"two\" is not a number");
    CHECK_THROWS_WITH(parse("ply\nformat ascii 1.0\nelement vertex 1\nproperty half x\nend_header\n", PointFormat::Ply),
                      "p.ply: PLY property x has unknown type \"half\"");
    CHECK_THROWS_WITH(parse("ply\nformat binary_little_endian 1.0\nelement vertex 99999999999\n" + xyz + "end_header\n",
                            PointFormat::Ply),
                      "p.ply: PLY data is truncated (element vertex declares 99999999999 entries)");
    CHECK_THROWS_WITH(parse("ply\nformat ascii 1.0\nelement vertex 1\n" + xyz + "end_header\n1 nan 3\n", PointFormat::Ply),
                      "p.ply: point 0 has a non-finite y coordinate");
}

TEST_CASE("npy points: (N, 3) float32, (N, 4) float64, errors") {
    const std::vector<float> p32 = {1, 2, 3, 4, 5, 6};
    auto b = ddtest::encode_npy<float>({2, 3}, p32);
    CHECK(parse_points(b.data(), b.size(), PointFormat::Npy, "p.npy") == p32);
    b = ddtest::encode_npy<double>({2, 4}, {1, 2, 3, 9, 4, 5, 6, 9});
    CHECK(parse_points(b.data(), b.size(), PointFormat::Npy, "p.npy") == p32);

    b = ddtest::encode_npy<float>({3, 2}, p32);
    CHECK_THROWS_WITH(parse_points(b.data(), b.size(), PointFormat::Npy, "p.npy"),
                      "p.npy: expected point array of shape (N, 3) (or (N, C), C >= 3), got (3, 2)");
    b = ddtest::encode_npy<float>({6}, p32);
    CHECK_THROWS_WITH(parse_points(b.data(), b.size(), PointFormat::Npy, "p.npy"),
                      "p.npy: expected point array of shape (N, 3) (or (N, C), C >= 3), got (6,)");
    b = ddtest::encode_npy<float>({2, 3}, p32);
    b.pop_back();
    CHECK_THROWS_WITH(parse_points(b.data(), b.size(), PointFormat::Npy, "p.npy"),
                      "p.npy: .npy data has 23 bytes, shape (2, 3) of float32 needs 24");
    b = ddtest::encode_npy<float>({2, 3}, p32);
    b[10 + std::string(b.begin() + 10, b.end()).find("<f4") + 1] = 'i';  // '<f4' -> '<i4'
    CHECK_THROWS_WITH(parse_points(b.data(), b.size(), PointFormat::Npy, "p.npy"),
                      "p.npy: expected float32 or float64 data, got dtype '<i4'");
    const std::string junk = "PK\x03\x04 zip file";
    CHECK_THROWS_WITH(parse_points(reinterpret_cast<const uint8_t*>(junk.data()), junk.size(), PointFormat::Npy, "p.npz"),
                      "p.npz: not a NumPy .npy file (bad magic)");
}

TEST_CASE("depth maps: npy metres and png16 with a scale") {
    ddtest::TempDir dir("dd-lidar");
    ddtest::write_bytes(dir / "d.npy", ddtest::encode_npy<float>({2, 3}, {0, 1.5f, 2, 0, 0, 80}));
    DepthMap m = read_depth_map(dir / "d.npy", DepthFormat::Npy, 1.0f);
    CHECK(m.width == 3);
    CHECK(m.height == 2);
    CHECK(m.depth == std::vector<float>{0, 1.5f, 2, 0, 0, 80});

    const std::vector<uint16_t> px = {0, 1000, 2500, 65535};
    ddtest::write_png16(dir / "d.png", 2, 2, px.data());
    m = read_depth_map(dir / "d.png", DepthFormat::Png16, 0.001f);
    CHECK(m.width == 2);
    CHECK(m.depth[0] == 0);
    CHECK(m.depth[1] == doctest::Approx(1.0));
    CHECK(m.depth[2] == doctest::Approx(2.5));
    CHECK(m.depth[3] == doctest::Approx(65.535));

    ddtest::write_bytes(dir / "neg.npy", ddtest::encode_npy<float>({2, 2}, {0, 1, -2, 0}));
    CHECK_THROWS_WITH(read_depth_map(dir / "neg.npy", DepthFormat::Npy, 1.0f),
                      (dir / "neg.npy" + ": depth at row 1, column 0 is negative (expected a finite value >= 0, 0 = none)").c_str());
    ddtest::write_bytes(dir / "inf.npy", ddtest::encode_npy<double>({1, 2}, {0, INFINITY}));
    CHECK_THROWS_WITH(read_depth_map(dir / "inf.npy", DepthFormat::Npy, 1.0f),
                      (dir / "inf.npy" + ": depth at row 0, column 1 is not finite (expected a finite value >= 0, 0 = none)").c_str());
    ddtest::write_bytes(dir / "3d.npy", ddtest::encode_npy<float>({1, 2, 2}, {0, 1, 2, 3}));
    CHECK_THROWS_WITH(read_depth_map(dir / "3d.npy", DepthFormat::Npy, 1.0f),
                      (dir / "3d.npy" + ": expected a depth map of shape (H, W), got (1, 2, 2)").c_str());
    CHECK_THROWS_WITH(read_depth_map(dir / "d.png", DepthFormat::Png16, 0.0f),
                      (dir / "d.png" + ": depth scale must be a positive number, got 0").c_str());
    CHECK_THROWS_WITH(read_depth_map(dir / "d.npy", DepthFormat::Png16, 1.0f),
                      (dir / "d.npy" + ": not a PNG file").c_str());
}

TEST_CASE("format names") {
    PointFormat f;
    CHECK(point_format_from_name("kitti_bin", &f));
    CHECK(f == PointFormat::KittiBin);
    CHECK(std::string(point_format_name(PointFormat::NuscenesPcdBin)) == "nuscenes_pcd_bin");
    CHECK_FALSE(point_format_from_name("pcd", &f));
    DepthFormat d;
    CHECK(depth_format_from_name("png16", &d));
    CHECK_FALSE(depth_format_from_name("png", &d));
}
