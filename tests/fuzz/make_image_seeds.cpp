// Writes a small seed corpus for fuzz_image (first byte = the reader, as fuzz_image.cpp
// dispatches): 8-bit RGB and 16-bit grey PNGs from our writers, compressed and stored, and the
// files of tests/data/images (JPEGs: baseline, progressive, with restart markers and with them
// cut out, two the fuzzer found; PNGs: one it found, two decompression bombs, two Apple CgBI
// files; scripts/fuzz.sh runs from the repository root).
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "fuzz/seed_writer.h"
#include "pipeline/image_write.h"

namespace {

void put(const std::string& path, char which, const std::vector<uint8_t>& png) {
    write_seed(path, which + std::string(png.begin(), png.end()));
}

} // namespace

int main(int argc, char** argv) {
    const std::string d = seed_dir(argc, argv) + "/";
    const uint16_t depth16[6] = {0, 1000, 65535, 7, 0, 300};
    const std::vector<uint8_t> png16 = dd::encode_png_gray16(depth16, 3, 2);
    put(d + "depth16.png", 1, png16);
    put(d + "depth16_stored.png", 1, dd::encode_png_gray16(depth16, 3, 2, dd::PngDeflate::Stored));
    put(d + "grey16_as_image.png", 0, png16);  // the RGB reader converts it
    // Our RGB writer has no in-memory form: written, read back.
    const uint8_t rgb[2 * 2 * 3] = {255, 0, 0, 0, 255, 0, 0, 0, 255, 90, 90, 90};
    const std::string tmp = d + "rgb.tmp";
    dd::write_png_rgb8(tmp, rgb, 2, 2);
    std::ifstream f(tmp, std::ios::binary);
    put(d + "rgb.png", 0, std::vector<uint8_t>(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()));
    std::remove(tmp.c_str());
    for (const char* name : {"baseline_422.jpg", "progressive_420.jpg", "progressive_grey.jpg", "restart_420.jpg",
                             "restart_progressive.jpg", "restart_missing.jpg", "huffman_overflow.jpg",
                             "fill_before_soi.jpg", "png_distance_31.png", "png_bomb.png", "png_bomb_interlaced.png",
                             "cgbi_valid.png", "cgbi_distance_30.png"}) {
        const std::string src = std::string("tests/data/images/") + name;
        std::ifstream in(src, std::ios::binary);
        if (!in) {
            std::perror(src.c_str());
            return 1;
        }
        put(d + name, 0, std::vector<uint8_t>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()));
    }
    return 0;
}
