// PNG writers for the outputs. 8-bit gray / RGB go through stb_image_write; 16-bit gray (depth
// in cm, S_pix x1000, confidence x60000) has its own encoder because stb writes 8-bit only.
// Every write is atomic (temporary name, then rename); errors are dd::Error naming the file.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace dd {

enum class PngDeflate {
    Compressed,  // per-row adaptive filter + stb's zlib compressor (the default: ~3-10x smaller)
    Stored,      // filter 0 + uncompressed "stored" deflate blocks: trivially correct, large
};

// PNG bytes of a width x height 16-bit grayscale image (row-major samples).
std::vector<uint8_t> encode_png_gray16(const uint16_t* pixels, int width, int height,
                                       PngDeflate deflate = PngDeflate::Compressed);

void write_png_gray16(const std::string& path, const uint16_t* pixels, int width, int height,
                      PngDeflate deflate = PngDeflate::Compressed);
void write_png_gray8(const std::string& path, const uint8_t* pixels, int width, int height);
void write_png_rgb8(const std::string& path, const uint8_t* rgb, int width, int height);  // RGBRGB…

// Checksums used by the encoder (exposed for tests): PNG chunk CRC-32, zlib Adler-32.
uint32_t crc32_png(const uint8_t* data, size_t n, uint32_t crc = 0);
uint32_t adler32(const uint8_t* data, size_t n, uint32_t adler = 1);

} // namespace dd
