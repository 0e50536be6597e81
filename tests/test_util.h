// Shared helpers for the tests: seeded random data and error measures.
#pragma once
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace ddtest {

inline std::vector<float> random_floats(size_t n, uint32_t seed, float lo = -1.0f, float hi = 1.0f) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> dist(lo, hi);
    std::vector<float> v(n);
    for (float& x : v) x = dist(rng);
    return v;
}

// max |a - b| / (max |b| + tiny): a scale-aware error for whole tensors.
inline double max_rel_error(const float* a, const double* b, size_t n) {
    double num = 0, den = 1e-30;
    for (size_t i = 0; i < n; ++i) {
        num = std::fmax(num, std::fabs(double(a[i]) - b[i]));
        den = std::fmax(den, std::fabs(b[i]));
    }
    return num / den;
}

inline double max_rel_error(const std::vector<float>& a, const std::vector<double>& b) {
    return a.size() == b.size() ? max_rel_error(a.data(), b.data(), a.size()) : INFINITY;
}

// Directory with the committed test data (set by CTest; falls back to the source layout).
inline std::string data_dir() {
    const char* d = std::getenv("DD_TEST_DATA");
    return d ? d : "tests/data";
}

} // namespace ddtest
