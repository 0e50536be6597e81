// Order statistics shared by the post-processing steps.
#pragma once
#include <vector>

namespace dd {

// torch.quantile's default (linear interpolation between the sorted values at
// pos = q·(n − 1), float32 rank, torch.lerp), by selection. `values` is reordered.
// Throws dd::Error for an empty set. Upstream subsamples 100 000 values at random when there
// are more; we always use all of them.
float quantile_linear(std::vector<float>& values, float q);

} // namespace dd
