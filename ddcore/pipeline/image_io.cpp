#include "pipeline/image_io.h"

#include <algorithm>
#include <atomic>
#include <cfloat>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "pipeline/file_util.h"
#include "pipeline/image_prescan.h"
#include "tensor/error.h"

// The one translation unit with stb_image's implementation (static: no clash with other users).
#define STB_IMAGE_IMPLEMENTATION
#define STB_IMAGE_STATIC
#define STBI_NO_STDIO  // we read files ourselves for clear open errors
#define STBI_FAILURE_USERMSG
// JPEG and PNG only, as documented: stb's other decoders (TGA has no magic number, so almost any
// bytes start one) would widen what a stray or hostile file can reach.
#define STBI_ONLY_JPEG
#define STBI_ONLY_PNG
// stb's buffers start filled with one byte (0 unless a test sets another), so that where a
// damaged file leaves part of the image undecoded the pixels are the same every run, and the
// fuzz target can find such files by decoding with two fill bytes.
namespace {
std::atomic<unsigned char> g_decoder_fill{0};
void* stbi_malloc_filled(size_t size) {
    void* p = std::malloc(size);
    if (p) std::memset(p, g_decoder_fill.load(std::memory_order_relaxed), size);
    return p;
}
void* stbi_realloc_filled(void* p, size_t old_size, size_t new_size) {
    unsigned char* q = static_cast<unsigned char*>(std::realloc(p, new_size));
    if (q && new_size > old_size)
        std::memset(q + old_size, g_decoder_fill.load(std::memory_order_relaxed), new_size - old_size);
    return q;
}
} // namespace
#define STBI_MALLOC(size) stbi_malloc_filled(size)
#define STBI_REALLOC_SIZED(p, old_size, new_size) stbi_realloc_filled(p, old_size, new_size)
#define STBI_FREE(p) std::free(p)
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

namespace dd {

void set_decoder_fill_byte(unsigned char byte) { g_decoder_fill.store(byte, std::memory_order_relaxed); }

namespace {

int checked_len(size_t size, const std::string& name) {
    if (size > size_t(INT32_MAX)) fail("%s: file too large for an image (%zu bytes)", name.c_str(), size);
    return int(size);
}

// A header may claim any size up to stb's 2^24 per side, and stb allocates the whole image
// before it finds the pixel data missing: refuse what no camera makes (a 16k x 4k panorama
// still fits) before decoding.
constexpr int64_t kMaxImagePixels = int64_t(1) << 26;

void check_dimensions(int w, int h, const std::string& name) {
    if (int64_t(w) * h > kMaxImagePixels)
        fail("%s: the image is %d x %d pixels, more than the %lld this reader accepts", name.c_str(), w, h,
             (long long)kMaxImagePixels);
}

} // namespace

Image8 decode_image_rgb8(const uint8_t* data, size_t size, const std::string& name) {
    if (size == 0) fail("%s: empty file, expected a JPEG or PNG image", name.c_str());
    const std::string jpeg_problem = jpeg_fault(data, size);
    if (!jpeg_problem.empty()) fail("%s: %s", name.c_str(), jpeg_problem.c_str());
    const int len = checked_len(size, name);
    const std::string png_problem = png_fault(data, size);
    if (!png_problem.empty()) fail("%s: not a readable JPEG or PNG image (%s)", name.c_str(), png_problem.c_str());
    int w = 0, h = 0, comp = 0;
    if (stbi_info_from_memory(data, len, &w, &h, &comp)) check_dimensions(w, h, name);  // else stbi_load says why
    unsigned char* px = stbi_load_from_memory(data, len, &w, &h, &comp, 3);
    if (!px) fail("%s: not a readable JPEG or PNG image (%s)", name.c_str(), stbi_failure_reason());
    Image8 img;
    img.width = w;
    img.height = h;
    img.rgb.assign(px, px + size_t(w) * h * 3);
    stbi_image_free(px);
    return img;
}

Image8 load_image_rgb8(const std::string& path) {
    const std::vector<uint8_t> bytes = read_file_bytes(path);
    return decode_image_rgb8(bytes.data(), bytes.size(), path);
}

Image16 decode_png_gray16(const uint8_t* data, size_t size, const std::string& name) {
    if (!is_png(data, size)) fail("%s: not a PNG file", name.c_str());
    const int len = checked_len(size, name);
    const std::string png_problem = png_fault(data, size);
    if (!png_problem.empty()) fail("%s: not a readable PNG image (%s)", name.c_str(), png_problem.c_str());
    int w = 0, h = 0, comp = 0;
    if (!stbi_info_from_memory(data, len, &w, &h, &comp))
        fail("%s: not a readable PNG image (%s)", name.c_str(), stbi_failure_reason());
    if (comp != 1 || !stbi_is_16_bit_from_memory(data, len))
        fail("%s: expected a single-channel 16-bit PNG, got %d channel(s) of %d bits", name.c_str(), comp,
             stbi_is_16_bit_from_memory(data, len) ? 16 : 8);
    check_dimensions(w, h, name);
    stbi_us* px = stbi_load_16_from_memory(data, len, &w, &h, &comp, 1);
    if (!px) fail("%s: not a readable PNG image (%s)", name.c_str(), stbi_failure_reason());
    Image16 img;
    img.width = w;
    img.height = h;
    img.pixels.assign(px, px + size_t(w) * h);
    stbi_image_free(px);
    return img;
}

Image16 load_png_gray16(const std::string& path) {
    const std::vector<uint8_t> bytes = read_file_bytes(path);
    return decode_png_gray16(bytes.data(), bytes.size(), path);
}

// ---- INTER_AREA ------------------------------------------------------------------------------

namespace {

unsigned char round_u8(float v) {  // saturate_cast<uchar>(float): cvRound, half to even
    const long r = std::lrintf(v);
    return (unsigned char)(r < 0 ? 0 : r > 255 ? 255 : r);
}

struct Tap {
    int d, s;      // destination index, source index
    float alpha;   // weight
};

// OpenCV computeResizeAreaTab: the source cells overlapping [d·scale, (d+1)·scale), each weighted
// by its overlap / the footprint (clipped at the image end).
std::vector<Tap> area_taps(int ssize, int dsize, double scale) {
    std::vector<Tap> tab;
    for (int dx = 0; dx < dsize; ++dx) {
        const double fsx1 = dx * scale, fsx2 = fsx1 + scale;
        const double cell = std::min(scale, ssize - fsx1);
        int sx1 = int(std::ceil(fsx1)), sx2 = int(std::floor(fsx2));
        sx2 = std::min(sx2, ssize - 1);
        sx1 = std::min(sx1, sx2);
        if (sx1 - fsx1 > 1e-3) tab.push_back({dx, sx1 - 1, float((sx1 - fsx1) / cell)});
        for (int sx = sx1; sx < sx2; ++sx) tab.push_back({dx, sx, float(1.0 / cell)});
        if (fsx2 - sx2 > 1e-3) tab.push_back({dx, sx2, float(std::min(std::min(fsx2 - sx2, 1.0), cell) / cell)});
    }
    return tab;
}

void area_fast(const unsigned char* src, int sw, int sh, int cn, unsigned char* dst, int dw, int dh, int kx, int ky) {
    const float inv_area = 1.f / float(kx * ky);
    for (int dy = 0; dy < dh; ++dy)
        for (int dx = 0; dx < dw; ++dx)
            for (int c = 0; c < cn; ++c) {
                int sum = 0;
                for (int y = dy * ky; y < dy * ky + ky; ++y)
                    for (int x = dx * kx; x < dx * kx + kx; ++x) sum += src[(size_t(y) * sw + x) * cn + c];
                dst[(size_t(dy) * dw + dx) * cn + c] =
                    kx == 2 && ky == 2 ? (unsigned char)((sum + 2) >> 2) : round_u8(float(sum) * inv_area);
            }
    (void)sh;
}

void area_general(const unsigned char* src, int sw, int sh, int cn, unsigned char* dst, int dw, int dh,
                  double scale_x, double scale_y) {
    const std::vector<Tap> xtab = area_taps(sw, dw, scale_x), ytab = area_taps(sh, dh, scale_y);
    const size_t row = size_t(dw) * cn;
    std::vector<float> buf(row), sum(row, 0.f);
    int prev_dy = ytab.front().d;
    auto flush = [&](int dy) {
        unsigned char* D = dst + size_t(dy) * row;
        for (size_t i = 0; i < row; ++i) D[i] = round_u8(sum[i]);
    };
    for (const Tap& yt : ytab) {
        const unsigned char* S = src + size_t(yt.s) * sw * cn;
        std::fill(buf.begin(), buf.end(), 0.f);
        for (const Tap& xt : xtab)
            for (int c = 0; c < cn; ++c) buf[size_t(xt.d) * cn + c] += S[size_t(xt.s) * cn + c] * xt.alpha;
        if (yt.d != prev_dy) {
            flush(prev_dy);
            for (size_t i = 0; i < row; ++i) sum[i] = yt.alpha * buf[i];
            prev_dy = yt.d;
        } else {
            for (size_t i = 0; i < row; ++i) sum[i] += yt.alpha * buf[i];
        }
    }
    flush(prev_dy);
}

// One axis of OpenCV's area-mode linear coefficients (resize() with INTER_AREA when enlarging).
void linear_area_axis(int ssize, int dsize, double scale, double inv_scale, std::vector<int>& ofs,
                      std::vector<short>& a0, std::vector<short>& a1, int* xmax) {
    ofs.resize(dsize);
    a0.resize(dsize);
    a1.resize(dsize);
    *xmax = dsize;
    for (int d = 0; d < dsize; ++d) {
        int s = int(std::floor(d * scale));
        float f = float((d + 1) - (s + 1) * inv_scale);
        f = f <= 0 ? 0.f : f - std::floor(f);
        if (s < 0) f = 0, s = 0;
        if (s + 1 >= ssize) {
            *xmax = std::min(*xmax, d);
            if (s >= ssize - 1) f = 0, s = ssize - 1;
        }
        ofs[d] = s;
        auto fix = [](float v) { return (short)std::clamp<long>(std::lrintf(v * 2048.f), -32768, 32767); };
        a0[d] = fix(1.f - f);
        a1[d] = fix(f);
    }
}

void linear_area(const unsigned char* src, int sw, int sh, int cn, unsigned char* dst, int dw, int dh,
                 double scale_x, double scale_y, double inv_x, double inv_y) {
    std::vector<int> xofs, yofs(dh);
    std::vector<short> xa0, xa1, ya0(dh), ya1(dh);
    int xmax = 0;
    linear_area_axis(sw, dw, scale_x, inv_x, xofs, xa0, xa1, &xmax);
    // Rows: same coefficients, but the offsets are not clamped here; the row fetch clamps them
    // (OpenCV's clip()).
    for (int d = 0; d < dh; ++d) {
        int s = int(std::floor(d * scale_y));
        float f = float((d + 1) - (s + 1) * inv_y);
        f = f <= 0 ? 0.f : f - std::floor(f);
        yofs[d] = s;
        ya0[d] = (short)std::lrintf((1.f - f) * 2048.f);
        ya1[d] = (short)std::lrintf(f * 2048.f);
    }
    const size_t row = size_t(dw) * cn;
    std::vector<int> h0(row), h1(row);
    auto hresize = [&](int sy, std::vector<int>& out) {
        sy = sy < 0 ? 0 : sy >= sh ? sh - 1 : sy;
        const unsigned char* S = src + size_t(sy) * sw * cn;
        for (int dx = 0; dx < dw; ++dx)
            for (int c = 0; c < cn; ++c) {
                const int sx = xofs[dx] * cn + c;
                out[size_t(dx) * cn + c] =
                    dx < xmax ? S[sx] * xa0[dx] + S[sx + cn] * xa1[dx] : S[sx] * xa0[dx];
            }
    };
    for (int dy = 0; dy < dh; ++dy) {
        hresize(yofs[dy], h0);
        hresize(yofs[dy] + 1, h1);
        unsigned char* D = dst + size_t(dy) * row;
        for (size_t i = 0; i < row; ++i) {
            const int v = (h0[i] * ya0[dy] + h1[i] * ya1[dy] + (1 << 21)) >> 22;  // FixedPtCast<22>
            D[i] = (unsigned char)std::clamp(v, 0, 255);
        }
    }
}

} // namespace

void resize_area(const unsigned char* src, int src_w, int src_h, int channels, unsigned char* dst, int dst_w,
                 int dst_h) {
    if (src_w <= 0 || src_h <= 0 || dst_w <= 0 || dst_h <= 0 || channels <= 0)
        fail("resize_area: sizes must be positive (source %dx%d, target %dx%d, %d channels)", src_w, src_h, dst_w,
             dst_h, channels);
    if (src_w == dst_w && src_h == dst_h) {
        std::memcpy(dst, src, size_t(src_w) * src_h * channels);
        return;
    }
    const double inv_x = double(dst_w) / src_w, inv_y = double(dst_h) / src_h;
    const double scale_x = 1. / inv_x, scale_y = 1. / inv_y;
    if (scale_x >= 1 && scale_y >= 1) {
        const int ix = int(std::lround(scale_x)), iy = int(std::lround(scale_y));
        if (std::fabs(scale_x - ix) < DBL_EPSILON && std::fabs(scale_y - iy) < DBL_EPSILON)
            area_fast(src, src_w, src_h, channels, dst, dst_w, dst_h, ix, iy);
        else
            area_general(src, src_w, src_h, channels, dst, dst_w, dst_h, scale_x, scale_y);
        return;
    }
    linear_area(src, src_w, src_h, channels, dst, dst_w, dst_h, scale_x, scale_y, inv_x, inv_y);
}

std::vector<unsigned char> resize_area(const std::vector<unsigned char>& src, int src_w, int src_h, int channels,
                                       int dst_w, int dst_h) {
    if (src.size() != size_t(src_w) * src_h * channels)
        fail("resize_area: source has %zu bytes, expected %dx%dx%d", src.size(), src_w, src_h, channels);
    std::vector<unsigned char> out(size_t(dst_w) * dst_h * channels);
    resize_area(src.data(), src_w, src_h, channels, out.data(), dst_w, dst_h);
    return out;
}

} // namespace dd
