// libFuzzer target for the image readers (pipeline/image_io.h): camera images (JPEG / PNG to RGB8)
// and 16-bit depth-map PNGs. Any input must either decode or throw dd::Error. The first byte
// picks the reader, the rest is the file. Apart from fuzz_lidar because decoding a large image
// is slow and would starve the point-cloud readers of runs.
#include <cstddef>
#include <cstdint>

#include "pipeline/image_io.h"
#include "tensor/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size == 0) return 0;
    const uint8_t* body = data + 1;
    const size_t n = size - 1;
    try {
        if (data[0] % 2 == 0) {
            const dd::Image8 im = dd::decode_image_rgb8(body, n, "fuzz.img");
            if (im.rgb.size() != size_t(im.width) * size_t(im.height) * 3) __builtin_trap();
        } else {
            const dd::Image16 im = dd::decode_png_gray16(body, n, "fuzz.png");
            if (im.pixels.size() != size_t(im.width) * size_t(im.height)) __builtin_trap();
        }
    } catch (const dd::Error&) {
    }
    return 0;
}
