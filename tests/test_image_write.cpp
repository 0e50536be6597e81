// PNG writers: the 16-bit encoder decoded by an independent decoder (stb_image's own static copy,
// compiled into this test), 8-bit gray / RGB round trips, checksums, atomic writes.
#include <doctest/doctest.h>

#include <sys/stat.h>

#include <cstdint>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wimplicit-fallthrough"
#endif
#include <stb/stb_image.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#include "gguf_test_util.h"
#include "pipeline/atomic_file.h"
#include "pipeline/image_write.h"
#include "tensor/error.h"

using namespace dd;
using ddtest::TempDir;

namespace {

// Test images that exercise every PNG filter choice: ramps (Sub/Up/Avg/Paeth win), noise (None
// wins), steps, the extreme values, and a row wider than one stored deflate block (65535 bytes).
std::vector<uint16_t> test_image16(int w, int h, uint32_t seed) {
    std::mt19937 rng(seed);
    std::vector<uint16_t> v(size_t(w) * h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            uint16_t value;
            switch ((y / 3) % 4) {
                case 0: value = uint16_t(x * 37 + y * 1000); break;          // smooth ramp
                case 1: value = uint16_t(rng()); break;                      // noise
                case 2: value = x < w / 2 ? 0 : 65535; break;                // step, extremes
                default: value = uint16_t((x * x + 3 * y) * 11); break;      // curved
            }
            v[size_t(y) * w + x] = value;
        }
    return v;
}

void check_decodes_to(const std::vector<uint8_t>& png, const std::vector<uint16_t>& want, int w, int h) {
    int dw = 0, dh = 0, ch = 0;
    stbi_us* got = stbi_load_16_from_memory(png.data(), int(png.size()), &dw, &dh, &ch, 0);
    REQUIRE_MESSAGE(got != nullptr, stbi_failure_reason());
    CHECK(dw == w);
    CHECK(dh == h);
    CHECK(ch == 1);
    size_t mismatches = 0;
    for (size_t i = 0; i < want.size(); ++i) mismatches += got[i] != want[i];
    CHECK(mismatches == 0);
    stbi_image_free(got);
}

} // namespace

TEST_CASE("image_write: CRC-32 and Adler-32 match their published check values") {
    const std::string digits = "123456789";
    CHECK(crc32_png(reinterpret_cast<const uint8_t*>(digits.data()), digits.size()) == 0xCBF43926u);
    const std::string iend = "IEND";
    CHECK(crc32_png(reinterpret_cast<const uint8_t*>(iend.data()), iend.size()) == 0xAE426082u);
    const std::string wiki = "Wikipedia";
    CHECK(adler32(reinterpret_cast<const uint8_t*>(wiki.data()), wiki.size()) == 0x11E60398u);
    // Incremental use gives the same result as one call.
    const uint8_t* d = reinterpret_cast<const uint8_t*>(digits.data());
    CHECK(crc32_png(d + 4, 5, crc32_png(d, 4)) == 0xCBF43926u);
    std::vector<uint8_t> big(200000, 0xFF);  // exercises the modulo schedule
    CHECK(adler32(big.data() + 70000, big.size() - 70000, adler32(big.data(), 70000)) == adler32(big.data(), big.size()));
}

TEST_CASE("image_write: 16-bit PNG decodes to every value with stb_image (stored and compressed)") {
    for (PngDeflate mode : {PngDeflate::Stored, PngDeflate::Compressed}) {
        for (auto [w, h] : {std::pair{1, 1}, std::pair{7, 5}, std::pair{504, 280}, std::pair{40000, 2}}) {
            INFO("mode " << (mode == PngDeflate::Stored ? "stored" : "compressed") << ", " << w << "x" << h);
            const std::vector<uint16_t> img = test_image16(w, h, uint32_t(w * 31 + h));
            check_decodes_to(encode_png_gray16(img.data(), w, h, mode), img, w, h);
        }
    }
}

TEST_CASE("image_write: the stored encoding is byte-exact where the format fixes it") {
    const uint16_t px[2] = {0x0102, 0xFFFE};
    const std::vector<uint8_t> png = encode_png_gray16(px, 2, 1, PngDeflate::Stored);
    const std::vector<uint8_t> sig = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    CHECK(std::vector<uint8_t>(png.begin(), png.begin() + 8) == sig);
    // IHDR: length 13, width 2, height 1, depth 16, colour type 0 (grey).
    const std::vector<uint8_t> ihdr = {0, 0, 0, 13, 'I', 'H', 'D', 'R', 0, 0, 0, 2, 0, 0, 0, 1, 16, 0, 0, 0, 0};
    CHECK(std::vector<uint8_t>(png.begin() + 8, png.begin() + 29) == ihdr);
    // IDAT payload: zlib header, one final stored block of 5 bytes (filter 0 + two big-endian
    // samples), Adler-32 of those 5 bytes.
    const size_t idat = 8 + 25;
    CHECK(std::string(png.begin() + long(idat) + 4, png.begin() + long(idat) + 8) == "IDAT");
    const std::vector<uint8_t> raw = {0, 0x01, 0x02, 0xFF, 0xFE};
    const uint32_t a = adler32(raw.data(), raw.size());
    const std::vector<uint8_t> z = {0x78, 0x01, 0x01, 5, 0, 0xFA, 0xFF, 0, 0x01, 0x02, 0xFF, 0xFE,
                                    uint8_t(a >> 24), uint8_t(a >> 16), uint8_t(a >> 8), uint8_t(a)};
    CHECK(std::vector<uint8_t>(png.begin() + long(idat) + 8, png.begin() + long(idat) + 8 + long(z.size())) == z);
    CHECK(std::string(png.end() - 8, png.end() - 4) == "IEND");
}

TEST_CASE("image_write: files round-trip through stbi_load_16 / stbi_load and leave no temporary") {
    TempDir dir;
    const std::vector<uint16_t> img16 = test_image16(33, 17, 5);
    const std::string p16 = dir.file("sub/dir/depth.png");  // parent folders are created
    write_png_gray16(p16, img16.data(), 33, 17);
    CHECK(!std::filesystem::exists(p16 + ".tmp"));
    {
        const std::vector<uint8_t> bytes = ddtest::read_bytes(p16);
        check_decodes_to(bytes, img16, 33, 17);
    }

    std::vector<uint8_t> gray(12 * 9), rgb(12 * 9 * 3);
    for (size_t i = 0; i < gray.size(); ++i) gray[i] = uint8_t(i * 7);
    for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = uint8_t(i * 13 + 1);
    write_png_gray8(dir.file("g.png"), gray.data(), 12, 9);
    write_png_rgb8(dir.file("c.png"), rgb.data(), 12, 9);
    for (auto [name, want, channels] : {std::tuple{"g.png", &gray, 1}, std::tuple{"c.png", &rgb, 3}}) {
        const std::vector<uint8_t> bytes = ddtest::read_bytes(dir.file(name));
        int w = 0, h = 0, ch = 0;
        stbi_uc* got = stbi_load_from_memory(bytes.data(), int(bytes.size()), &w, &h, &ch, 0);
        REQUIRE(got != nullptr);
        CHECK(w == 12);
        CHECK(h == 9);
        CHECK(ch == channels);
        CHECK(std::vector<uint8_t>(got, got + want->size()) == *want);
        stbi_image_free(got);
    }
}

TEST_CASE("image_write: errors name the file and leave nothing behind") {
    TempDir dir;
    const uint16_t px = 1;
    CHECK_THROWS_WITH_AS(write_png_gray16(dir.file("bad.png"), &px, 0, 1), doctest::Contains("bad.png: 16-bit PNG: cannot write a 0x1 PNG"), Error);
    CHECK(!std::filesystem::exists(dir.file("bad.png")));
    // A directory where the file should go: the open fails, with the temporary's name.
    std::filesystem::create_directories(dir.file("taken.png.tmp"));
    CHECK_THROWS_WITH_AS(write_png_gray8(dir.file("taken.png"), reinterpret_cast<const uint8_t*>(&px), 1, 1),
                         doctest::Contains("taken.png.tmp: cannot open for writing"), Error);
    CHECK(!std::filesystem::exists(dir.file("taken.png")));
    // An uncommitted AtomicFile removes its temporary.
    {
        AtomicFile f(dir.file("partial.bin"));
        f.write("abc", 3);
        CHECK(std::filesystem::exists(dir.file("partial.bin.tmp")));
    }
    CHECK(!std::filesystem::exists(dir.file("partial.bin.tmp")));
    CHECK(!std::filesystem::exists(dir.file("partial.bin")));
}

TEST_CASE("AtomicFile: a link is written through; a directory, pipe or dangling link is refused") {
    TempDir dir;
    write_file_atomic(dir.file("target.bin"), "old", 3);
    std::filesystem::create_symlink("target.bin", dir.file("link.bin"));
    write_file_atomic(dir.file("link.bin"), "new!", 4);
    CHECK(std::filesystem::is_symlink(dir.file("link.bin")));
    CHECK(std::filesystem::file_size(dir.file("target.bin")) == 4);
    CHECK(!std::filesystem::exists(dir.file("target.bin.tmp")));

    std::filesystem::create_directories(dir.file("folder.bin"));
    CHECK_THROWS_WITH_AS(write_file_atomic(dir.file("folder.bin"), "x", 1),
                         (dir.file("folder.bin") + ": exists and is not a regular file (a directory); refusing to replace it").c_str(),
                         Error);
    REQUIRE(mkfifo(dir.file("pipe.bin").c_str(), 0600) == 0);
    CHECK_THROWS_WITH_AS(write_file_atomic(dir.file("pipe.bin"), "x", 1),
                         (dir.file("pipe.bin") + ": exists and is not a regular file (a device, pipe or socket); refusing to replace it").c_str(),
                         Error);
    std::filesystem::create_symlink("nowhere.bin", dir.file("dangling.bin"));
    CHECK_THROWS_WITH_AS(write_file_atomic(dir.file("dangling.bin"), "x", 1),
                         (dir.file("dangling.bin") + ": is a link to a missing file; refusing to write through it").c_str(), Error);
    CHECK(std::filesystem::is_symlink(dir.file("dangling.bin")));
}
