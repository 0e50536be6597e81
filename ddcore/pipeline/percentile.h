// numpy's np.percentile (default 'linear' method) for the saver's colour map and the
// gradient metrics, reproducing numpy 1.x (upstream pins numpy < 2) on a float32 array.
#pragma once
#include <vector>

namespace dd {

// np.percentile(values, q), q in [0, 100]: virtual index (n − 1)·(q/100) in float64, the two
// neighbouring order statistics a ≤ b, their difference b − a in float32, and the blend in
// float64 — a + (b − a)·γ, or b − (b − a)·(1 − γ) when γ ≥ 0.5 (numpy's _lerp). The result is
// float64, as numpy returns for a float32 array. `values` is reordered (selection, O(n));
// values are assumed finite. dd::Error for an empty set.
double percentile_linear(std::vector<float>& values, double q);

} // namespace dd
