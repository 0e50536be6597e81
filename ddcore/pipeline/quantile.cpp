#include "quantile.h"

#include <algorithm>
#include <cmath>

#include "tensor/error.h"

namespace dd {

float quantile_linear(std::vector<float>& v, float q) {
    if (v.empty()) fail("quantile of an empty set");
    // torch.quantile, linear: rank = q·(n − 1) in float32, lerp between the neighbouring order
    // statistics (bit-exact against the fixtures; a double rank differs by ~1e-6).
    const float rank = q * float(v.size() - 1);
    const size_t lo = std::min(size_t(rank), v.size() - 1), hi = std::min(size_t(std::ceil(rank)), v.size() - 1);
    std::nth_element(v.begin(), v.begin() + long(lo), v.end());
    const float below = v[lo];
    const float above = hi == lo ? below : *std::min_element(v.begin() + long(lo) + 1, v.end());
    const float t = rank - float(lo);
    return t < 0.5f ? below + t * (above - below) : above - (above - below) * (1.0f - t);  // torch.lerp
}

} // namespace dd
