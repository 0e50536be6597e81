// Helpers shared by the quantization tests: an exact, libm-free input generator, the
// golden input rows behind the ggml hashes, whole-vector quantize / dequantize, and the
// golden-hash check.
#pragma once
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <vector>

#include <doctest/doctest.h>

#include "tensor/dtype.h"
#include "tensor/quant.h"
#include "test_util.h"

namespace ddtest {

// Deterministic generator whose values are exact in float (24-bit integers over 2^23), so
// the same input can be rebuilt anywhere without depending on libm.
struct Lcg {
    uint64_t s;
    uint32_t next24() {
        s = s * 6364136223846793005ULL + 1442695040888963407ULL;
        return uint32_t(s >> 40);
    }
    float uniform() { return float(int(next24()) - (1 << 23)) / float(1 << 23); } // [-1, 1)
    int below(int n) { return int(next24() % uint32_t(n)); }
};

// Rows of blocks that exercise the awkward paths: exact .5 ties, sign ties on the max,
// zeros, constants, one outlier, and scales small enough to make d subnormal or zero in fp16.
inline std::vector<float> golden_input(int nblocks) {
    Lcg r{12345};
    std::vector<float> x(size_t(nblocks) * 32);
    for (int b = 0; b < nblocks; ++b) {
        float* v = &x[size_t(b) * 32];
        const float scale = std::ldexp(1.0f, b % 21 - 10);
        switch (b % 10) {
        case 0: for (int j = 0; j < 32; ++j) v[j] = r.uniform() * scale; break;
        case 1: for (int j = 0; j < 32; ++j) v[j] = r.uniform() * scale + 3 * scale; break;
        case 2: // Q8_0 ties: d = scale exactly, x / d = k + 0.5
            for (int j = 0; j < 32; ++j) v[j] = (float(r.below(200) - 100) + 0.5f) * scale;
            v[r.below(32)] = 127 * scale;
            break;
        case 3: // Q4_0/Q5_0 truncation boundaries: d = 1, x + 8.5 lands on integers
            for (int j = 0; j < 32; ++j) v[j] = float(r.below(15) - 7) + 0.5f;
            v[r.below(32)] = -8;
            break;
        case 4: for (int j = 0; j < 32; ++j) v[j] = 0; break;
        case 5: { const float c = r.uniform() * scale; for (int j = 0; j < 32; ++j) v[j] = c; break; }
        case 6: // |max| tie: the first one (negative) must win
            for (int j = 0; j < 32; ++j) v[j] = r.uniform() * 0.5f;
            v[3] = -1.0f; v[20] = 1.0f;
            break;
        case 7:
            for (int j = 0; j < 32; ++j) v[j] = r.uniform();
            v[r.below(32)] = (b & 1 ? -1 : 1) * 30000.0f;
            break;
        case 8: for (int j = 0; j < 32; ++j) v[j] = r.uniform() * std::ldexp(1.0f, -20); break;
        default: for (int j = 0; j < 32; ++j) v[j] = r.uniform() * std::ldexp(1.0f, -40); break;
        }
    }
    return x;
}

inline std::vector<uint8_t> quantize(dd::DType t, const std::vector<float>& x) {
    std::vector<uint8_t> q(dd::dtype_row_bytes(t, int64_t(x.size())));
    dd::quantize_row(t, x.data(), q.data(), int64_t(x.size()));
    return q;
}

inline std::vector<float> dequantize(dd::DType t, const std::vector<uint8_t>& q, size_t n) {
    std::vector<float> y(n);
    dd::dequantize_row(t, q.data(), y.data(), int64_t(n));
    return y;
}

inline std::vector<float> round_trip(dd::DType t, const std::vector<float>& x) {
    return dequantize(t, quantize(t, x), x.size());
}

// Hashes (fnv1a) of a type's quantized bytes of x and of their dequantized floats.
struct GoldenHash {
    dd::DType t;
    uint64_t quant, dequant;
};

inline void check_golden_hashes(const std::vector<float>& x, std::initializer_list<GoldenHash> golden) {
    for (const GoldenHash& g : golden) {
        CAPTURE(std::string(dd::dtype_name(g.t)));
        const std::vector<uint8_t> q = quantize(g.t, x);
        CHECK(fnv1a(q.data(), q.size()) == g.quant);
        const std::vector<float> y = dequantize(g.t, q, x.size());
        CHECK(fnv1a(y.data(), y.size() * 4) == g.dequant);
    }
}

} // namespace ddtest
