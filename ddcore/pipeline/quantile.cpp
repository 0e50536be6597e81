#include "quantile.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "tensor/error.h"

namespace dd {

namespace {

// Unsigned keys in the floats' order (negative floats reversed below the positive ones).
uint32_t order_key(float f) {
    uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    return u & 0x80000000u ? ~u : u | 0x80000000u;
}

constexpr int kBucketBits = 16;

} // namespace

bool quantile_linear(const float* v, const uint8_t* skip, int64_t n, float q, float* result) {
    // Radix selection: a histogram of the keys' top 16 bits finds the buckets that hold the two
    // order statistics, and only those buckets' values are selected among (a 4 x 6 clip's
    // 3.4 M depths: a few thousand). nth_element over all of them took 36 ms.
    std::vector<uint32_t> hist(size_t(1) << kBucketBits, 0);
    size_t count = 0;
    for (int64_t i = 0; i < n; ++i) {
        if (skip && skip[i]) continue;
        if (std::isnan(v[i])) {
            *result = std::numeric_limits<float>::quiet_NaN();
            return true;
        }
        ++hist[order_key(v[i]) >> (32 - kBucketBits)];
        ++count;
    }
    if (count == 0) return false;
    // torch.quantile, linear: rank = q·(n − 1) in float32, lerp between the neighbouring order
    // statistics (bit-exact against the fixtures; a double rank differs by ~1e-6).
    const float rank = q * float(count - 1);
    const size_t lo = std::min(size_t(rank), count - 1), hi = std::min(size_t(std::ceil(rank)), count - 1);
    // Bucket of order statistic lo, and the number of values in the buckets below it.
    size_t below_lo = 0, b_lo = 0;
    while (below_lo + hist[b_lo] <= lo) below_lo += hist[b_lo++];
    // hi is lo or lo + 1: in the same bucket, or the first value of the next non-empty one.
    const bool hi_same = hi - below_lo < hist[b_lo];
    size_t b_hi = b_lo;
    if (!hi_same)
        while (hist[++b_hi] == 0) {}
    std::vector<float> in_lo, in_hi;
    in_lo.reserve(hist[b_lo]);
    for (int64_t i = 0; i < n; ++i) {
        if (skip && skip[i]) continue;
        const uint32_t b = order_key(v[i]) >> (32 - kBucketBits);
        if (b == b_lo) in_lo.push_back(v[i]);
        else if (b == b_hi) in_hi.push_back(v[i]);
    }
    const size_t k = lo - below_lo;
    std::nth_element(in_lo.begin(), in_lo.begin() + long(k), in_lo.end());
    const float below = in_lo[k];
    float above = below;
    if (hi != lo)
        above = hi_same ? *std::min_element(in_lo.begin() + long(k) + 1, in_lo.end())
                        : *std::min_element(in_hi.begin(), in_hi.end());
    const float t = rank - float(lo);
    *result = t < 0.5f ? below + t * (above - below) : above - (above - below) * (1.0f - t);  // torch.lerp
    return true;
}

float quantile_linear(const std::vector<float>& values, float q) {
    float r = 0;
    if (!quantile_linear(values.data(), nullptr, int64_t(values.size()), q, &r)) fail("quantile of an empty set");
    return r;
}

} // namespace dd
