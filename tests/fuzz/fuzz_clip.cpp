// libFuzzer target for clip.json (pipeline/clip_json.h), the file dd-run and the C API read from
// users: any input must either load or throw dd::Error. The input is written as clip.json into a
// scratch directory that also holds a valid 8x4 RGB image (a.png), a 16-bit depth map the same
// size (d.png) and a KITTI point cloud (p.bin), so inputs that name them reach the image, depth
// map and LiDAR code as well as the JSON validation.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "pipeline/clip_json.h"
#include "pipeline/image_write.h"
#include "tensor/error.h"

namespace {

std::string g_dir;

void write_file(const std::string& path, const void* data, size_t n) {
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f || std::fwrite(data, 1, n, f) != n) __builtin_trap();  // the harness itself is broken
    std::fclose(f);
}

} // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
    g_dir = (std::filesystem::temp_directory_path() / ("fuzz-clip-" + std::to_string(getpid()))).string();
    std::filesystem::create_directories(g_dir);
    std::atexit([] { std::filesystem::remove_all(g_dir); });
    std::vector<uint8_t> rgb(8 * 4 * 3);
    for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = uint8_t(i * 7);
    dd::write_png_rgb8(g_dir + "/a.png", rgb.data(), 8, 4);
    std::vector<uint16_t> depth(8 * 4, 0);
    depth[5] = 5000;
    depth[20] = 12000;
    dd::write_png_gray16(g_dir + "/d.png", depth.data(), 8, 4);
    const float points[] = {1, 0, 5, 0, -1, 0.5f, 10, 0, 0, 0, 20, 0};
    write_file(g_dir + "/p.bin", points, sizeof points);
    return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string path = g_dir + "/clip.json";
    write_file(path, data, size);
    try {
        dd::ClipJsonInfo info;
        const dd::RawClip clip = dd::load_clip_json(path, dd::ClipLoadOptions{}, &info);
        if (clip.images.size() != size_t(clip.frames) * size_t(clip.views)) __builtin_trap();
        if (!clip.lidar.empty() && clip.lidar.size() != size_t(clip.frames)) __builtin_trap();
    } catch (const dd::Error&) {
    }
    return 0;
}
