#include "quantile.h"

#include <algorithm>
#include <cmath>

#include "tensor/error.h"

namespace dd {

float quantile_linear(std::vector<float>& v, double q) {
    if (v.empty()) fail("quantile of an empty set");
    const double pos = q * double(v.size() - 1);
    const size_t lo = size_t(std::floor(pos));
    std::nth_element(v.begin(), v.begin() + long(lo), v.end());
    const float a = v[lo];
    if (lo + 1 >= v.size()) return a;
    const float b = *std::min_element(v.begin() + long(lo) + 1, v.end());
    // torch.lerp in float: a + w·(b − a).
    const float w = float(pos - double(lo));
    return a + w * (b - a);
}

} // namespace dd
