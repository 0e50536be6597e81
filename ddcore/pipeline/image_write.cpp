#include "pipeline/image_write.h"

#include <cstdlib>
#include <cstring>

#include "pipeline/atomic_file.h"
#include "tensor/error.h"

// The only definition of stb_image_write in ddcore (stb_image, the reader, lives in image_io.cpp).
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC  // private copy: no clash with a host application's own stb
#define STBI_WRITE_NO_STDIO
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wunused-function"
#endif
#include <stb/stb_image_write.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

namespace dd {

namespace {

void check_size(const std::string& what, int width, int height, int bytes_per_pixel) {
    // PNG allows 2^31 − 1 per side; stb's int arithmetic needs the row data to fit an int.
    if (width <= 0 || height <= 0 || (int64_t(width) * bytes_per_pixel + 1) * height > int64_t(INT32_MAX) / 2)
        fail("%s: cannot write a %dx%d PNG", what.c_str(), width, height);
}

void put_be32(std::vector<uint8_t>& out, uint32_t v) {
    const uint8_t b[4] = {uint8_t(v >> 24), uint8_t(v >> 16), uint8_t(v >> 8), uint8_t(v)};
    out.insert(out.end(), b, b + 4);
}

void put_chunk(std::vector<uint8_t>& out, const char type[4], const uint8_t* data, size_t n) {
    put_be32(out, uint32_t(n));
    const size_t start = out.size();
    out.insert(out.end(), type, type + 4);
    out.insert(out.end(), data, data + n);
    put_be32(out, crc32_png(out.data() + start, n + 4));  // CRC covers type + data
}

// zlib stream of `raw` with stored (BTYPE 00) deflate blocks of at most 65535 bytes.
std::vector<uint8_t> zlib_stored(const std::vector<uint8_t>& raw) {
    std::vector<uint8_t> z;
    z.reserve(raw.size() + raw.size() / 65535 * 5 + 16);
    z.push_back(0x78), z.push_back(0x01);  // CM 8, 32K window, no dict, FCHECK: 0x7801 % 31 == 0
    size_t pos = 0;
    do {
        const size_t len = std::min<size_t>(65535, raw.size() - pos);
        const bool final = pos + len == raw.size();
        z.push_back(final ? 1 : 0);  // BFINAL, BTYPE 00; the rest of the byte is padding
        z.push_back(uint8_t(len)), z.push_back(uint8_t(len >> 8));
        z.push_back(uint8_t(~len)), z.push_back(uint8_t(~len >> 8));
        z.insert(z.end(), raw.begin() + long(pos), raw.begin() + long(pos + len));
        pos += len;
    } while (pos < raw.size());
    put_be32(z, adler32(raw.data(), raw.size()));
    return z;
}

uint8_t paeth(int a, int b, int c) {
    const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
    return uint8_t(pa <= pb && pa <= pc ? a : pb <= pc ? b : c);
}

// Filters one row of `bpp`-byte pixels into out (filter type byte first), choosing the type
// with the smallest sum of |signed residual| (the PNG spec's recommended heuristic).
void filter_row(const uint8_t* row, const uint8_t* prev, size_t n, int bpp, uint8_t* out, std::vector<uint8_t>& tmp) {
    tmp.resize(n);
    long best_cost = -1;
    for (int type = 0; type <= 4; ++type) {
        long cost = 0;
        for (size_t i = 0; i < n; ++i) {
            const int a = i >= size_t(bpp) ? row[i - bpp] : 0, b = prev ? prev[i] : 0;
            const int c = prev && i >= size_t(bpp) ? prev[i - bpp] : 0;
            int pred = 0;
            switch (type) {
                case 1: pred = a; break;
                case 2: pred = b; break;
                case 3: pred = (a + b) >> 1; break;
                case 4: pred = paeth(a, b, c); break;
                default: break;
            }
            tmp[i] = uint8_t(row[i] - pred);
            cost += std::abs(int(int8_t(tmp[i])));
        }
        if (best_cost < 0 || cost < best_cost) {
            best_cost = cost;
            out[0] = uint8_t(type);
            std::memcpy(out + 1, tmp.data(), n);
        }
    }
}

struct ByteSink {
    std::vector<uint8_t> bytes;
    static void put(void* ctx, void* data, int size) {
        auto* s = static_cast<ByteSink*>(ctx);
        s->bytes.insert(s->bytes.end(), static_cast<uint8_t*>(data), static_cast<uint8_t*>(data) + size);
    }
};

void write_png8(const std::string& path, const uint8_t* pixels, int width, int height, int channels) {
    check_size(path, width, height, channels);
    if (!pixels) fail("%s: no pixel data", path.c_str());
    ByteSink sink;
    if (!stbi_write_png_to_func(&ByteSink::put, &sink, width, height, channels, pixels, width * channels))
        fail("%s: PNG encoding failed", path.c_str());
    write_file_atomic(path, sink.bytes);
}

} // namespace

uint32_t crc32_png(const uint8_t* data, size_t n, uint32_t crc) {
    static uint32_t table[256];
    static const bool init = [] {
        for (uint32_t i = 0; i < 256; ++i) {
            uint32_t c = i;
            for (int k = 0; k < 8; ++k) c = c & 1 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
            table[i] = c;
        }
        return true;
    }();
    (void)init;
    crc = ~crc;
    for (size_t i = 0; i < n; ++i) crc = table[(crc ^ data[i]) & 0xFF] ^ (crc >> 8);
    return ~crc;
}

uint32_t adler32(const uint8_t* data, size_t n, uint32_t adler) {
    uint64_t a = adler & 0xFFFF, b = adler >> 16;
    for (size_t i = 0; i < n; ++i) {
        a += data[i];
        b += a;
        if ((i & 4095) == 4095) a %= 65521, b %= 65521;  // stays far below 2^64 in between
    }
    a %= 65521, b %= 65521;
    return uint32_t(b << 16 | a);
}

std::vector<uint8_t> encode_png_gray16(const uint16_t* pixels, int width, int height, PngDeflate deflate) {
    check_size("16-bit PNG", width, height, 2);
    if (!pixels) fail("16-bit PNG: no pixel data");
    const size_t row_bytes = size_t(width) * 2;

    // Scanlines: filter byte + big-endian samples (PNG's byte order).
    std::vector<uint8_t> raw(size_t(height) * (row_bytes + 1));
    std::vector<uint8_t> be(row_bytes), prev_be(row_bytes), tmp;
    for (int y = 0; y < height; ++y) {
        const uint16_t* src = pixels + size_t(y) * width;
        for (int x = 0; x < width; ++x) be[2 * x] = uint8_t(src[x] >> 8), be[2 * x + 1] = uint8_t(src[x]);
        uint8_t* out = raw.data() + size_t(y) * (row_bytes + 1);
        if (deflate == PngDeflate::Stored) {
            out[0] = 0;
            std::memcpy(out + 1, be.data(), row_bytes);
        } else {
            filter_row(be.data(), y ? prev_be.data() : nullptr, row_bytes, 2, out, tmp);
        }
        std::swap(be, prev_be);
    }

    std::vector<uint8_t> z;
    if (deflate == PngDeflate::Stored) {
        z = zlib_stored(raw);
    } else {
        int zlen = 0;
        unsigned char* c = stbi_zlib_compress(raw.data(), int(raw.size()), &zlen, stbi_write_png_compression_level);
        if (!c) fail("16-bit PNG: zlib compression failed (out of memory?)");
        z.assign(c, c + zlen);
        STBIW_FREE(c);
    }

    std::vector<uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    std::vector<uint8_t> ihdr;
    put_be32(ihdr, uint32_t(width)), put_be32(ihdr, uint32_t(height));
    const uint8_t rest[5] = {16, 0, 0, 0, 0};  // bit depth 16, grayscale, deflate, filter 0, no interlace
    ihdr.insert(ihdr.end(), rest, rest + 5);
    put_chunk(png, "IHDR", ihdr.data(), ihdr.size());
    put_chunk(png, "IDAT", z.data(), z.size());
    put_chunk(png, "IEND", nullptr, 0);
    return png;
}

void write_png_gray16(const std::string& path, const uint16_t* pixels, int width, int height, PngDeflate deflate) {
    std::vector<uint8_t> png;
    try {
        png = encode_png_gray16(pixels, width, height, deflate);
    } catch (const Error& e) {
        fail("%s: %s", path.c_str(), e.what());
    }
    write_file_atomic(path, png);
}

void write_png_gray8(const std::string& path, const uint8_t* pixels, int width, int height) {
    write_png8(path, pixels, width, height, 1);
}

void write_png_rgb8(const std::string& path, const uint8_t* rgb, int width, int height) {
    write_png8(path, rgb, width, height, 3);
}

} // namespace dd
