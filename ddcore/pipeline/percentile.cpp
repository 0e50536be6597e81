#include "tensor/fp_strict.h"

#include "pipeline/percentile.h"

#include <algorithm>
#include <cmath>

#include "tensor/error.h"

namespace dd {

double percentile_linear(std::vector<float>& v, double q) {
    if (v.empty()) fail("percentile of an empty set");
    const size_t n = v.size();
    const double vi = double(n - 1) * (q / 100.0);
    size_t lo = 0, hi = 0;
    if (vi >= double(n - 1)) {
        lo = hi = n - 1;
    } else if (vi > 0) {
        lo = size_t(std::floor(vi));
        hi = lo + 1;
    }
    const double gamma = vi - double(lo);
    std::nth_element(v.begin(), v.begin() + long(lo), v.end());
    const float a = v[lo];
    const float b = hi == lo ? a : *std::min_element(v.begin() + long(lo) + 1, v.end());
    const float diff = b - a;  // float32, as numpy subtracts the two float32 neighbours
    return gamma >= 0.5 ? double(b) - double(diff) * (1.0 - gamma) : double(a) + double(diff) * gamma;
}

} // namespace dd
