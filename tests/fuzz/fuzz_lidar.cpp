// libFuzzer target for the LiDAR / depth-map readers (pipeline/lidar_io.h): any input must either
// parse or throw dd::Error. The first byte picks the reader, the rest is the file.
#include <cstddef>
#include <cstdint>

#include "pipeline/lidar_io.h"
#include "tensor/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size == 0) return 0;
    const uint8_t which = data[0] % 5;
    const uint8_t* body = data + 1;
    const size_t n = size - 1;
    try {
        if (which == 4) {
            const dd::DepthMap m = dd::parse_depth_npy(body, n, 0.001f, "fuzz.npy");
            if (m.depth.size() != size_t(m.width) * size_t(m.height)) __builtin_trap();
        } else {
            static const dd::PointFormat formats[4] = {dd::PointFormat::NuscenesPcdBin, dd::PointFormat::KittiBin,
                                                       dd::PointFormat::Ply, dd::PointFormat::Npy};
            const std::vector<float> xyz = dd::parse_points(body, n, formats[which], "fuzz.points");
            if (xyz.size() % 3 != 0) __builtin_trap();
        }
    } catch (const dd::Error&) {
    }
    return 0;
}
