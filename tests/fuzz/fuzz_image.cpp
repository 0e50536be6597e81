// libFuzzer target for the image readers (pipeline/image_io.h): camera images (JPEG / PNG to RGB8)
// and 16-bit depth-map PNGs. Any input must either decode or throw dd::Error, and decode to the
// same pixels whatever the decoder's buffers held before (decoded again with another fill byte):
// otherwise some pixels are memory that no decoding step wrote. The first byte picks the
// reader, the rest is the file. Apart from fuzz_lidar because decoding a large image is slow
// and would starve the point-cloud readers of runs.
#include <cstddef>
#include <cstdint>
#include <string>

#include "pipeline/image_io.h"
#include "tensor/error.h"

namespace {

// Decodes with the decoder's buffers filled with 0x00, then with 0xA5 (see above).
template <class Image, class Pixels>
void decode_twice(Image (*decode)(const uint8_t*, size_t, const std::string&), Pixels Image::*pixels,
                  size_t channels, const uint8_t* body, size_t n) {
    dd::set_decoder_fill_byte(0x00);
    const Image first = decode(body, n, "fuzz.img");
    if ((first.*pixels).size() != size_t(first.width) * size_t(first.height) * channels) __builtin_trap();
    dd::set_decoder_fill_byte(0xA5);
    const Image second = decode(body, n, "fuzz.img");
    dd::set_decoder_fill_byte(0x00);
    if (second.width != first.width || second.height != first.height || second.*pixels != first.*pixels)
        __builtin_trap();
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size == 0) return 0;
    const uint8_t* body = data + 1;
    const size_t n = size - 1;
    try {
        if (data[0] % 2 == 0)
            decode_twice(dd::decode_image_rgb8, &dd::Image8::rgb, 3, body, n);
        else
            decode_twice(dd::decode_png_gray16, &dd::Image16::pixels, 1, body, n);
    } catch (const dd::Error&) {
    }
    return 0;
}
