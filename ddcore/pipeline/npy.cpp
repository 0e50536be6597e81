#include "pipeline/npy.h"

#include <cstring>

#include "pipeline/atomic_file.h"
#include "tensor/error.h"

namespace dd {

namespace {

std::string numpy_shape(const std::vector<int64_t>& shape) {
    if (shape.size() == 1) return "(" + std::to_string(shape[0]) + ",)";
    std::string s = "(";
    for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
    return s + ")";
}

bool host_little_endian() {
    const uint16_t one = 1;
    uint8_t b;
    std::memcpy(&b, &one, 1);
    return b == 1;
}

} // namespace

std::vector<uint8_t> encode_npy_f32(const float* data, const std::vector<int64_t>& shape) {
    int64_t count = 1;
    for (int64_t d : shape) {
        if (d < 0) fail("npy: negative dimension %lld", (long long)d);
        count *= d;
    }
    std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': " + numpy_shape(shape) + ", }";
    // magic(6) + version(2) + header_len(2) + header + '\n', padded with spaces to a multiple of 64.
    const size_t unpadded = 10 + header.size() + 1;
    header.append((64 - unpadded % 64) % 64, ' ');
    header += '\n';
    if (header.size() > 65535) fail("npy: header too long for format 1.0 (%zu bytes)", header.size());

    const uint8_t prefix[10] = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0, uint8_t(header.size()), uint8_t(header.size() >> 8)};
    const size_t at = 10 + header.size();
    std::vector<uint8_t> out(at + size_t(count) * 4);
    std::memcpy(out.data(), prefix, 10);
    std::memcpy(out.data() + 10, header.data(), header.size());
    if (count) std::memcpy(out.data() + at, data, size_t(count) * 4);
    if (!host_little_endian())
        for (size_t i = at; i < out.size(); i += 4) std::swap(out[i], out[i + 3]), std::swap(out[i + 1], out[i + 2]);
    return out;
}

void write_npy_f32(const std::string& path, const float* data, const std::vector<int64_t>& shape) {
    std::vector<uint8_t> bytes;
    try {
        bytes = encode_npy_f32(data, shape);
    } catch (const Error& e) {
        fail("%s: %s", path.c_str(), e.what());
    }
    write_file_atomic(path, bytes);
}

} // namespace dd
