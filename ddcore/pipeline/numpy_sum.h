// numpy's pairwise summation (the add.reduce inner loop of a contiguous 1-D array), so means
// of float32 / float64 arrays round exactly as numpy's .mean() does.
#pragma once
#include <cstddef>
#include <limits>

namespace dd {

// Sum of a[0..n) in T: below 8 values a plain loop; up to 128 eight interleaved partial sums
// combined as ((r0+r1)+(r2+r3))+((r4+r5)+(r6+r7)) plus the tail; above that the two halves
// (split at a multiple of 8) recursively.
template <typename T>
T numpy_pairwise_sum(const T* a, size_t n) {
    if (n < 8) {
        T res = T(0);
        for (size_t i = 0; i < n; ++i) res += a[i];
        return res;
    }
    if (n <= 128) {
        T r[8];
        for (int j = 0; j < 8; ++j) r[j] = a[j];
        size_t i = 8;
        for (; i < n - n % 8; i += 8)
            for (int j = 0; j < 8; ++j) r[j] += a[i + j];
        T res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; ++i) res += a[i];
        return res;
    }
    size_t n2 = n / 2;
    n2 -= n2 % 8;
    return numpy_pairwise_sum(a, n2) + numpy_pairwise_sum(a + n2, n - n2);
}

// numpy .mean() of a contiguous array: pairwise sum, then divided by n in T. NaN when empty.
template <typename T>
T numpy_mean(const T* a, size_t n) {
    return n ? numpy_pairwise_sum(a, n) / T(n) : std::numeric_limits<T>::quiet_NaN();
}

} // namespace dd
