// Test helpers for image files (TempDir and raw reads/writes: test_util.h): PNG/JPEG writers
// (stb_image_write, static so it cannot clash with ddcore) and a minimal 16-bit grey PNG encoder
// (stb_image_write has none).
#pragma once
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#endif
#include <stb/stb_image_write.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#include "test_util.h"

namespace ddtest {


inline void write_png_rgb(const std::string& path, int w, int h, const unsigned char* rgb) {
    std::filesystem::create_directories(std::filesystem::path(path).parent_path());
    stbi_write_png(path.c_str(), w, h, 3, rgb, w * 3);
}
inline void write_jpg_rgb(const std::string& path, int w, int h, const unsigned char* rgb, int quality = 95) {
    std::filesystem::create_directories(std::filesystem::path(path).parent_path());
    stbi_write_jpg(path.c_str(), w, h, 3, rgb, quality);
}

namespace png16_detail {
inline uint32_t crc32(const uint8_t* p, size_t n, uint32_t c = 0xffffffffu) {
    for (size_t i = 0; i < n; ++i) {
        c ^= p[i];
        for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return c;
}
inline void be32(std::vector<uint8_t>& o, uint32_t v) {
    for (int s = 24; s >= 0; s -= 8) o.push_back(uint8_t(v >> s));
}
inline void chunk(std::vector<uint8_t>& o, const char* type, const std::vector<uint8_t>& data) {
    be32(o, uint32_t(data.size()));
    std::vector<uint8_t> td(type, type + 4);
    td.insert(td.end(), data.begin(), data.end());
    o.insert(o.end(), td.begin(), td.end());
    be32(o, crc32(td.data(), td.size()) ^ 0xffffffffu);
}
} // namespace png16_detail

// Single-channel 16-bit PNG (zlib stored blocks, filter 0). channels = 3 writes RGB16 instead
// (for the "wrong kind of PNG" tests).
inline std::vector<uint8_t> encode_png16(int w, int h, const uint16_t* px, int channels = 1) {
    using namespace png16_detail;
    std::vector<uint8_t> raw;
    for (int y = 0; y < h; ++y) {
        raw.push_back(0);
        for (int x = 0; x < w * channels; ++x) {
            const uint16_t v = px[size_t(y) * w * channels + x];
            raw.push_back(uint8_t(v >> 8));
            raw.push_back(uint8_t(v));
        }
    }
    std::vector<uint8_t> z = {0x78, 0x01};
    size_t pos = 0;
    do {
        const size_t n = std::min<size_t>(65535, raw.size() - pos);
        z.push_back(pos + n == raw.size() ? 1 : 0);
        z.push_back(uint8_t(n));
        z.push_back(uint8_t(n >> 8));
        z.push_back(uint8_t(~n));
        z.push_back(uint8_t(~n >> 8));
        z.insert(z.end(), raw.begin() + long(pos), raw.begin() + long(pos + n));
        pos += n;
    } while (pos < raw.size());
    uint32_t a = 1, b = 0;
    for (uint8_t c : raw) a = (a + c) % 65521, b = (b + a) % 65521;
    be32(z, (b << 16) | a);
    std::vector<uint8_t> out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    std::vector<uint8_t> ihdr;
    be32(ihdr, uint32_t(w));
    be32(ihdr, uint32_t(h));
    ihdr.push_back(16);
    ihdr.push_back(channels == 1 ? 0 : 2);
    ihdr.push_back(0);
    ihdr.push_back(0);
    ihdr.push_back(0);
    chunk(out, "IHDR", ihdr);
    chunk(out, "IDAT", z);
    chunk(out, "IEND", {});
    return out;
}
inline void write_png16(const std::string& path, int w, int h, const uint16_t* px, int channels = 1) {
    write_bytes(path, encode_png16(w, h, px, channels));
}

// NumPy .npy (version 1.0) of float32 or float64 values with the given shape, C order.
template <class T> std::vector<uint8_t> encode_npy(const std::vector<size_t>& shape, const std::vector<T>& v) {
    std::string shp = "(";
    for (size_t i = 0; i < shape.size(); ++i) shp += std::to_string(shape[i]) + (shape.size() == 1 || i + 1 < shape.size() ? ", " : "");
    shp += ")";
    std::string header = std::string("{'descr': '<f") + (sizeof(T) == 8 ? "8" : "4") +
                         "', 'fortran_order': False, 'shape': " + shp + ", }";
    while ((10 + header.size() + 1) % 64 != 0) header += ' ';
    header += '\n';
    const std::string prefix = std::string("\x93NUMPY\x01\x00", 8) + char(header.size() & 0xff) + char(header.size() >> 8);
    const std::string head = prefix + header;
    std::vector<uint8_t> out(head.begin(), head.end());
    const uint8_t* p = reinterpret_cast<const uint8_t*>(v.data());
    out.insert(out.end(), p, p + v.size() * sizeof(T));
    return out;
}

} // namespace ddtest
