// Order statistics shared by the post-processing steps.
#pragma once
#include <cstdint>
#include <vector>

namespace dd {

// torch.quantile's default (linear interpolation between the sorted values at
// pos = q·(n − 1), float32 rank, torch.lerp) of the values v[i] with skip[i] == 0 (skip null:
// all n). NaN if one of them is NaN, as torch.quantile. False (result untouched) when none is
// left. Upstream subsamples 100 000 values at random when there are more; we use all of them.
bool quantile_linear(const float* v, const uint8_t* skip, int64_t n, float q, float* result);
// The same over a whole vector; throws dd::Error for an empty one.
float quantile_linear(const std::vector<float>& values, float q);

} // namespace dd
