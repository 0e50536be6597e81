// Helpers shared by the GGUF tests: a byte checksum (TempDir, file reads and writes: test_util.h).
#pragma once
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "test_util.h"

namespace ddtest {


// FNV-1a, 64 bit: cheap to reproduce in the Python check.
inline uint64_t fnv1a(const void* data, size_t n) {
    const uint8_t* p = static_cast<const uint8_t*>(data);
    uint64_t h = 0xcbf29ce484222325ull;
    for (size_t i = 0; i < n; i++) h = (h ^ p[i]) * 0x100000001b3ull;
    return h;
}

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
