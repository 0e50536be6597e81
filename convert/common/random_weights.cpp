#include "random_weights.h"

#include <algorithm>
#include <cmath>

#include "tensor/fnv1a.h"

namespace dd {

namespace {

uint64_t splitmix64(uint64_t x) {
    x += 0x9e3779b97f4a7c15ull;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

int64_t fan_in(const TensorSpec& s) {
    switch (s.kind) {
    case TensorKind::Linear: return s.shape[1];
    case TensorKind::Conv: return s.shape[1] * s.shape[2] * s.shape[3];
    case TensorKind::ConvTranspose: return s.shape[0];  // kernel == stride: each output sees `in` inputs
    default: return 1;
    }
}

} // namespace

FloatReader random_reader(const TensorSpec& spec, uint64_t seed) {
    float stddev = 0, constant = 0;
    switch (spec.kind) {
    case TensorKind::Linear:
    case TensorKind::Conv:
    case TensorKind::ConvTranspose:
        stddev = std::min(0.02f, 1.0f / std::sqrt(float(fan_in(spec))));
        break;
    case TensorKind::Bias: stddev = 0.01f; break;
    case TensorKind::Embedding: stddev = 0.02f; break;
    case TensorKind::NormWeight: constant = 1.0f; break;
    case TensorKind::NormBias: constant = 0.0f; break;
    case TensorKind::LayerScale: constant = 0.1f; break;
    case TensorKind::Scalar: constant = 0.5f; break;
    }
    const uint64_t key = splitmix64(seed ^ fnv1a(spec.gguf.data(), spec.gguf.size()));
    const float half_width = stddev * std::sqrt(3.0f);  // uniform(-a, a) has std a / sqrt(3)
    return [key, half_width, constant](int64_t first, int64_t n, float* out) {
        if (half_width == 0) {
            std::fill(out, out + n, constant);
            return;
        }
#pragma omp parallel for schedule(static) if (n >= 65536)
        for (int64_t i = 0; i < n; i++) {
            const uint64_t r = splitmix64(key + uint64_t(first + i) * 0x9e3779b97f4a7c15ull);
            const float u = float(r >> 40) * (1.0f / 16777216.0f);  // [0, 1)
            out[i] = (2.0f * u - 1.0f) * half_width;
        }
    };
}

} // namespace dd
