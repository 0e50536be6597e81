// Writes a small seed corpus for fuzz_lidar: one valid file per reader (first byte = the reader,
// as fuzz_lidar.cpp dispatches), so the fuzzer starts inside each format.
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "fuzz/seed_writer.h"

namespace {

void put(const std::string& path, uint8_t which, const std::string& body) { write_seed(path, char(which) + body); }

std::string floats(const std::vector<float>& v) {
    std::string s(v.size() * 4, '\0');
    std::memcpy(&s[0], v.data(), s.size());
    return s;
}

std::string npy(const std::string& descr, const std::string& shape, const std::string& data) {
    std::string h = "{'descr': '" + descr + "', 'fortran_order': False, 'shape': " + shape + ", }";
    while ((10 + h.size() + 1) % 64) h += ' ';
    h += '\n';
    std::string s = std::string("\x93NUMPY\x01\x00", 8) + char(h.size() & 0xff) + char(h.size() >> 8) + h;
    return s + data;
}

} // namespace

int main(int argc, char** argv) {
    const std::string d = seed_dir(argc, argv) + "/";
    put(d + "nuscenes.bin", 0, floats({1, 2, 3, 4, 5, 6, 7, 8, 9, 10}));
    put(d + "kitti.bin", 1, floats({1, 2, 3, 4, 5, 6, 7, 8}));
    put(d + "ascii.ply", 2,
        "ply\nformat ascii 1.0\ncomment seed\nelement vertex 2\nproperty float x\nproperty float y\n"
        "property double z\nproperty uchar red\nproperty list uchar int idx\nelement face 1\n"
        "property list uchar int vertex_indices\nend_header\n1 2 3 255 1 0\n4 5 6 0 0\n3 0 1 1\n");
    std::string bin = "ply\nformat binary_little_endian 1.0\nelement meta 1\nproperty short a\nelement vertex 2\n"
                      "property double x\nproperty float y\nproperty float z\nproperty list uchar int i\nend_header\n";
    bin += std::string("\x01\x00", 2);
    for (int i = 0; i < 2; ++i) {
        const double x = 1.5 + i;
        const float yz[2] = {2.f, 3.f};
        bin.append(reinterpret_cast<const char*>(&x), 8);
        bin.append(reinterpret_cast<const char*>(yz), 8);
        bin += std::string("\x01\x07\x00\x00\x00", 5);
    }
    put(d + "binary.ply", 2, bin);
    std::string big = "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                      "property float z\nend_header\n";
    big += std::string("\x3f\x80\x00\x00\x40\x00\x00\x00\x40\x40\x00\x00", 12);
    put(d + "big.ply", 2, big);
    put(d + "points.npy", 3, npy("<f4", "(2, 3)", floats({1, 2, 3, 4, 5, 6})));
    std::string f64(8 * 4, '\0');
    const double v[4] = {1, 2, 3, 4};
    std::memcpy(&f64[0], v, 32);
    put(d + "points4.npy", 3, npy("<f8", "(1, 4)", f64));
    put(d + "depth.npy", 4, npy("<f4", "(2, 2)", floats({0, 1, 2, 0})));
    return 0;
}
