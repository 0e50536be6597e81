// Helpers shared by the GGUF tests (TempDir, file reads and writes, the fnv1a checksum: test_util.h).
#pragma once
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "test_util.h"

namespace ddtest {

// Deterministic pseudo-random bytes.
inline std::vector<uint8_t> pattern_bytes(size_t n, uint32_t seed) {
    std::vector<uint8_t> v(n);
    uint32_t x = seed * 2654435761u + 1;
    for (auto& b : v) {
        x ^= x << 13; x ^= x >> 17; x ^= x << 5;
        b = uint8_t(x >> 24);
    }
    return v;
}

} // namespace ddtest
