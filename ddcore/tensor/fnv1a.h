// 64-bit FNV-1a: a cheap, stable byte hash (random-weight seeds per tensor name, the CUDA
// backend's weight samples and graph keys, the tests' checksums, which Python reproduces).
#pragma once
#include <cstddef>
#include <cstdint>

namespace dd {

constexpr uint64_t kFnv1aBasis = 0xcbf29ce484222325ull;

inline uint64_t fnv1a_byte(uint64_t h, unsigned char b) { return (h ^ b) * 0x100000001b3ull; }

// Continues hash h over n bytes (start from kFnv1aBasis).
inline uint64_t fnv1a(const void* data, size_t n, uint64_t h = kFnv1aBasis) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) h = fnv1a_byte(h, p[i]);
    return h;
}

} // namespace dd
