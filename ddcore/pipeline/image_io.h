// Image decoding (JPEG / PNG and the other formats stb_image reads) and OpenCV-compatible
// INTER_AREA resizing of 8-bit images (pipeline.md §2).
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace dd {

struct Image8 {
    int width = 0, height = 0;
    std::vector<unsigned char> rgb;  // width·height·3, row-major HWC
};

struct Image16 {
    int width = 0, height = 0;
    std::vector<uint16_t> pixels;    // width·height, row-major
};

// Decodes to RGB8 (grey and alpha images are converted). dd::Error naming the file for a missing,
// unreadable or corrupt file.
Image8 load_image_rgb8(const std::string& path);
// Same from memory; `name` stands in for the path in messages.
Image8 decode_image_rgb8(const uint8_t* data, size_t size, const std::string& name);

// A single-channel 16-bit PNG (depth maps); anything else is a dd::Error naming the file.
Image16 load_png_gray16(const std::string& path);
Image16 decode_png_gray16(const uint8_t* data, size_t size, const std::string& name);

// The byte the decoder's buffers start as (0 unless set; process-wide). For the fuzz target:
// a file that decodes differently under two fill bytes has pixels no decoding step wrote.
void set_decoder_fill_byte(unsigned char byte);

// cv::resize(src, dst, (dst_w, dst_h), interpolation = INTER_AREA) for 8-bit images with
// `channels` interleaved channels:
//  * shrinking on both axes by integer factors: block mean (2x2: (sum + 2) >> 2, otherwise
//    sum · (1/area) rounded half to even), OpenCV's fast path;
//  * shrinking on both axes otherwise: area-coverage weights per axis (OpenCV's
//    computeResizeAreaTab), rows accumulated in float in OpenCV's order, rounded half to even;
//  * enlarging on either axis: OpenCV's INTER_AREA enlarge rule, bilinear with area-mode
//    coefficients in 11-bit fixed point (OpenCV's SIMD rows round slightly differently: ±1 level).
// pipeline.md §2 only needs the shrinking cases (1600x900 → 504x280).
// Same size: a copy.
void resize_area(const unsigned char* src, int src_w, int src_h, int channels, unsigned char* dst, int dst_w,
                 int dst_h);
std::vector<unsigned char> resize_area(const std::vector<unsigned char>& src, int src_w, int src_h, int channels,
                                       int dst_w, int dst_h);

} // namespace dd
