// Deterministic randomness: counter-based hashing (splitmix64), so every value depends only on
// the seed and what it is for — never on thread scheduling or the standard library's
// distributions (which differ between implementations).
#pragma once
#include <cmath>
#include <cstdint>

namespace synth {

inline uint64_t mix64(uint64_t z) {
    z += 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

inline uint64_t hash(uint64_t a, uint64_t b = 0, uint64_t c = 0, uint64_t d = 0) {
    return mix64(mix64(mix64(mix64(a) ^ b) ^ c) ^ d);
}

// Uniform in [0, 1) from a hash.
inline double unit(uint64_t h) { return double(h >> 11) * (1.0 / 9007199254740992.0); }

// A sequential stream, for building the scene.
struct Rng {
    uint64_t state;
    explicit Rng(uint64_t seed) : state(mix64(seed)) {}
    double uniform() { return unit(state = mix64(state)); }
    double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
    int below(int n) { return int(uniform() * n) % n; }
    bool chance(double p) { return uniform() < p; }
};

// Standard normal from two hashes (Box–Muller).
inline double normal(uint64_t h1, uint64_t h2) {
    const double u1 = 1.0 - unit(h1), u2 = unit(h2);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

} // namespace synth
