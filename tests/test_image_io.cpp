// Image decoding errors and INTER_AREA resizing against hand-computed values and an independent
// exact area-coverage reference.
#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "image_test_util.h"
#include "pipeline/image_io.h"
#include "tensor/error.h"

using namespace dd;

namespace {

// Exact area coverage in double: output pixel (dx, dy) covers [dx·s, (dx+1)·s) per axis.
std::vector<double> area_reference(const std::vector<unsigned char>& src, int sw, int sh, int cn, int dw, int dh) {
    auto weights = [](int ssize, int dsize) {
        std::vector<std::vector<std::pair<int, double>>> w(dsize);
        const double s = double(ssize) / dsize;
        for (int d = 0; d < dsize; ++d) {
            const double a = d * s, b = (d + 1) * s;
            for (int x = int(std::floor(a)); x < ssize && x < b; ++x) {
                const double o = std::fmin(b, x + 1.0) - std::fmax(a, double(x));
                if (o > 0) w[d].push_back({x, o / s});
            }
        }
        return w;
    };
    const auto wx = weights(sw, dw), wy = weights(sh, dh);
    std::vector<double> out(size_t(dw) * dh * cn, 0.0);
    for (int dy = 0; dy < dh; ++dy)
        for (int dx = 0; dx < dw; ++dx)
            for (int c = 0; c < cn; ++c) {
                double acc = 0;
                for (auto [y, ay] : wy[dy])
                    for (auto [x, ax] : wx[dx]) acc += ay * ax * src[(size_t(y) * sw + x) * cn + c];
                out[(size_t(dy) * dw + dx) * cn + c] = acc;
            }
    return out;
}

} // namespace

TEST_CASE("resize_area: 4x4 -> 2x2 is the block mean ((sum + 2) >> 2, OpenCV's 2x2 path)") {
    const std::vector<unsigned char> src = {
        10, 20, 100, 100,  //
        30, 40, 100, 100,  //
        0,  0,  1,   2,    //
        0,  2,  2,   2,    //
    };
    const auto out = resize_area(src, 4, 4, 1, 2, 2);
    CHECK(out == std::vector<unsigned char>{25, 100, 1, 2});  // 0.5 -> 1 and 1.75 -> 2 round up
}

TEST_CASE("resize_area: 6x3 -> 2x1 integer factor 3 is the block mean, rounded half to even") {
    std::vector<unsigned char> src(18);
    for (int i = 0; i < 18; ++i) src[i] = (unsigned char)(i * 10);
    // block 0: rows 0..2, cols 0..2 -> mean of {0,10,20,60,70,80,120,130,140} = 70
    const auto out = resize_area(src, 6, 3, 1, 2, 1);
    CHECK(out == std::vector<unsigned char>{70, 100});
}

TEST_CASE("resize_area: 3x1 -> 2x1 with fractional overlap") {
    // s = 1.5: out0 = (1·p0 + 0.5·p1)/1.5, out1 = (0.5·p1 + 1·p2)/1.5
    std::vector<unsigned char> rgb = {0, 255, 7, 30, 0, 7, 90, 3, 7};  // 3 pixels x 3 channels
    const auto out = resize_area(rgb, 3, 1, 3, 2, 1);
    CHECK(int(out[0]) == 10);
    CHECK(int(out[3]) == 70);
    CHECK(int(out[1]) == 170);  // 255·2/3
    CHECK(int(out[4]) == 2);    // 3·2/3
    CHECK(int(out[2]) == 7);
    CHECK(int(out[5]) == 7);
}

TEST_CASE("resize_area: 1600x900 -> 504x280 (the nuScenes resize)") {
    const int sw = 1600, sh = 900, dw = 504, dh = 280;
    SUBCASE("hand-computed single-column pattern") {
        // Only source column 3 is 255. s = 1600/504 = 3.1746: out col 0 covers 0.1746 of it,
        // out col 1 covers 4 − 3.1746 = 0.8254; divided by the footprint 3.1746.
        std::vector<unsigned char> src(size_t(sw) * sh, 0);
        for (int y = 0; y < sh; ++y) src[size_t(y) * sw + 3] = 255;
        const auto out = resize_area(src, sw, sh, 1, dw, dh);
        CHECK(int(out[0]) == 14);  // 255·0.174603/3.174603 = 14.03
        CHECK(int(out[1]) == 66);  // 255·0.825397/3.174603 = 66.30
        CHECK(int(out[2]) == 0);
        CHECK(int(out[size_t(dh - 1) * dw + 1]) == 66);
    }
    SUBCASE("constant stays constant") {
        std::vector<unsigned char> src(size_t(sw) * sh * 3, 0);
        for (size_t i = 0; i < src.size(); ++i) src[i] = (unsigned char)(i % 3 == 0 ? 255 : i % 3 == 1 ? 1 : 128);
        const auto out = resize_area(src, sw, sh, 3, dw, dh);
        int bad = 0;
        for (size_t i = 0; i < out.size(); ++i) bad += out[i] != (i % 3 == 0 ? 255 : i % 3 == 1 ? 1 : 128);
        CHECK(bad == 0);
    }
    SUBCASE("random image equals the exact area average rounded") {
        std::mt19937 rng(7);
        std::vector<unsigned char> src(size_t(sw) * sh * 3);
        for (auto& v : src) v = (unsigned char)(rng() & 255);
        const auto out = resize_area(src, sw, sh, 3, dw, dh);
        const auto ref = area_reference(src, sw, sh, 3, dw, dh);
        int bad = 0, near_half = 0;
        double mean_out = 0, mean_src = 0;
        for (size_t i = 0; i < out.size(); ++i) {
            const double frac = ref[i] - std::floor(ref[i]);
            if (std::fabs(frac - 0.5) < 1e-3) {
                ++near_half;  // float accumulation may round either way
                bad += std::fabs(out[i] - ref[i]) > 0.5 + 1e-3;
                continue;
            }
            bad += out[i] != (unsigned char)std::lround(ref[i]);
            mean_out += out[i];
        }
        for (unsigned char v : src) mean_src += v;
        CHECK(bad == 0);
        CHECK(near_half < int(out.size() / 100));
        CHECK(mean_out / double(out.size() - near_half) == doctest::Approx(mean_src / double(src.size())).epsilon(0.01));
    }
}

TEST_CASE("resize_area: shrinking by a non-integer factor on both axes, small exact case") {
    // 5x5 -> 2x2, s = 2.5: out(0,0) = rows/cols 0,1 full + 2 half, footprint 2.5x2.5.
    std::vector<unsigned char> src(25, 0);
    src[0] = 250;                 // weight (1/2.5)² = 0.16 in out(0,0)
    src[2 * 5 + 2] = 250;         // centre pixel: weight (0.5/2.5)² = 0.04 in every output
    const auto out = resize_area(src, 5, 5, 1, 2, 2);
    CHECK(int(out[0]) == 50);     // 250·0.16 + 250·0.04
    CHECK(int(out[1]) == 10);
    CHECK(int(out[2]) == 10);
    CHECK(int(out[3]) == 10);
}

TEST_CASE("resize_area: enlarging follows OpenCV's INTER_AREA enlarge rule") {
    const std::vector<unsigned char> two = {10, 21};
    CHECK(resize_area(two, 2, 1, 1, 4, 1) == std::vector<unsigned char>{10, 10, 21, 21});  // integer factor: replicate
    CHECK(resize_area(two, 2, 1, 1, 3, 1) == std::vector<unsigned char>{10, 16, 21});      // 15.5 rounds up
    const std::vector<unsigned char> col = {0, 100};
    CHECK(resize_area(col, 1, 2, 1, 1, 3) == std::vector<unsigned char>{0, 50, 100});
    CHECK(resize_area(two, 2, 1, 1, 2, 1) == two);
    CHECK_THROWS_WITH(resize_area(two, 2, 1, 1, 0, 1),
                      "resize_area: sizes must be positive (source 2x1, target 0x1, 1 channels)");
}

TEST_CASE("load_image_rgb8: PNG and JPEG round trip, grey converted to RGB") {
    ddtest::TempDir dir("dd-img");
    std::vector<unsigned char> rgb(8 * 5 * 3);
    for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = (unsigned char)(i * 7);
    ddtest::write_png_rgb(dir / "a.png", 8, 5, rgb.data());
    const Image8 png = load_image_rgb8(dir / "a.png");
    CHECK(png.width == 8);
    CHECK(png.height == 5);
    CHECK(png.rgb == rgb);

    std::vector<unsigned char> flat(16 * 16 * 3, 120);
    ddtest::write_jpg_rgb(dir / "b.jpg", 16, 16, flat.data());
    const Image8 jpg = load_image_rgb8(dir / "b.jpg");
    CHECK(jpg.width == 16);
    int off = 0;
    for (unsigned char v : jpg.rgb) off = std::max(off, std::abs(int(v) - 120));
    CHECK(off <= 2);

    const std::vector<unsigned char> grey = {0, 255};
    stbi_write_png((dir / "g.png").c_str(), 2, 1, 1, grey.data(), 2);
    CHECK(load_image_rgb8(dir / "g.png").rgb == std::vector<unsigned char>{0, 0, 0, 255, 255, 255});
}

TEST_CASE("load_image_rgb8: missing, empty, corrupt and truncated files") {
    ddtest::TempDir dir("dd-img");
    const std::string missing = dir / "none.jpg";
    CHECK_THROWS_WITH(load_image_rgb8(missing), ("cannot open \"" + missing + "\": No such file or directory").c_str());
    CHECK_THROWS_WITH(load_image_rgb8(dir.path), ("cannot open \"" + dir.path + "\": it is a directory").c_str());
    CHECK_THROWS_WITH(load_image_rgb8("/dev/zero"), "cannot open \"/dev/zero\": not a regular file");

    ddtest::write_text(dir / "empty.png", "");
    CHECK_THROWS_WITH(load_image_rgb8(dir / "empty.png"),
                      (dir / "empty.png" + ": empty file, expected a JPEG or PNG image").c_str());

    ddtest::write_text(dir / "text.jpg", "this is not an image at all");
    CHECK_THROWS_WITH(load_image_rgb8(dir / "text.jpg"),
                      (dir / "text.jpg" + ": not a readable JPEG or PNG image (Image not of any known type, or corrupt)").c_str());

    std::vector<unsigned char> rgb(64 * 64 * 3);
    for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = (unsigned char)((i * 31) ^ (i >> 5));
    ddtest::write_jpg_rgb(dir / "full.jpg", 64, 64, rgb.data());
    std::vector<uint8_t> jpg = ddtest::read_bytes(dir / "full.jpg");
    jpg.resize(jpg.size() / 2);
    ddtest::write_bytes(dir / "cut.jpg", jpg);
    CHECK_THROWS_WITH(load_image_rgb8(dir / "cut.jpg"),
                      (dir / "cut.jpg" + ": truncated JPEG (no end-of-image marker after the last scan)").c_str());

    ddtest::write_png_rgb(dir / "full.png", 64, 64, rgb.data());
    std::vector<uint8_t> png = ddtest::read_bytes(dir / "full.png");
    png.resize(png.size() / 2);
    ddtest::write_bytes(dir / "cut.png", png);
    CHECK_THROWS_WITH(load_image_rgb8(dir / "cut.png"),
                      doctest::Contains((dir / "cut.png" + ": not a readable JPEG or PNG image (").c_str()));
}

TEST_CASE("load_png_gray16: 16-bit grey only") {
    ddtest::TempDir dir("dd-img");
    const std::vector<uint16_t> px = {0, 1, 1000, 65535, 300, 7};
    ddtest::write_png16(dir / "d.png", 3, 2, px.data());
    const Image16 d = load_png_gray16(dir / "d.png");
    CHECK(d.width == 3);
    CHECK(d.height == 2);
    CHECK(d.pixels == px);

    const std::vector<uint16_t> rgb16(3 * 2 * 3, 5);
    ddtest::write_png16(dir / "rgb16.png", 3, 2, rgb16.data(), 3);
    CHECK_THROWS_WITH(load_png_gray16(dir / "rgb16.png"),
                      (dir / "rgb16.png" + ": expected a single-channel 16-bit PNG, got 3 channel(s) of 16 bits").c_str());
    const std::vector<unsigned char> grey8 = {1, 2};
    stbi_write_png((dir / "g8.png").c_str(), 2, 1, 1, grey8.data(), 2);
    CHECK_THROWS_WITH(load_png_gray16(dir / "g8.png"),
                      (dir / "g8.png" + ": expected a single-channel 16-bit PNG, got 1 channel(s) of 8 bits").c_str());
    ddtest::write_text(dir / "x.png", "JFIF....");
    CHECK_THROWS_WITH(load_png_gray16(dir / "x.png"), (dir / "x.png" + ": not a PNG file").c_str());
}

TEST_CASE("image readers refuse sizes the file cannot back: huge dimensions, chunk lengths past the end") {
    // A 41-byte PNG: signature, IHDR (10000 x 10000), IEND. stb would allocate the 300 MB image
    // (or 200 MB for 16-bit grey) before finding no pixel data.
    auto header_only = [](int bit_depth, int colour_type) {
        using namespace ddtest::png16_detail;
        std::vector<uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
        std::vector<uint8_t> ihdr;
        be32(ihdr, 10000);
        be32(ihdr, 10000);
        ihdr.insert(ihdr.end(), {uint8_t(bit_depth), uint8_t(colour_type), 0, 0, 0});
        chunk(png, "IHDR", ihdr);
        chunk(png, "IEND", {});
        return png;
    };
    const std::vector<uint8_t> rgb = header_only(8, 2), grey16 = header_only(16, 0);
    CHECK_THROWS_WITH(decode_image_rgb8(rgb.data(), rgb.size(), "big.png"),
                      "big.png: the image is 10000 x 10000 pixels, more than the 67108864 this reader accepts");
    CHECK_THROWS_WITH(decode_png_gray16(grey16.data(), grey16.size(), "big16.png"),
                      "big16.png: the image is 10000 x 10000 pixels, more than the 67108864 this reader accepts");
    // An IDAT chunk whose length field claims 2 GB that the file does not have: refused from the
    // chunk list (stb would grow its buffer to the claimed size first).
    std::vector<uint8_t> lying = header_only(8, 2);
    lying.resize(lying.size() - 12);  // drop IEND
    lying.insert(lying.end(), {0x80, 0x00, 0x00, 0x00, 'I', 'D', 'A', 'T', 0x78, 0x01});
    CHECK_THROWS_WITH(decode_image_rgb8(lying.data(), lying.size(), "lie.png"),
                      "lie.png: not a readable JPEG or PNG image (truncated PNG: the chunk at offset 33 claims 2147483648 "
                      "bytes and a CRC, 2 remain)");
    CHECK_THROWS_WITH(decode_png_gray16(lying.data(), lying.size(), "lie.png"),
                      "lie.png: not a readable PNG image (truncated PNG: the chunk at offset 33 claims 2147483648 bytes and a "
                      "CRC, 2 remain)");
}
