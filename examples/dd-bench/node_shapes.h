#pragma once
#include <functional>
#include <string>

#include "tensor/backend.h"

// "% of peak" of `flops` done in `seconds`, as the other dd-bench tables print it ("" if unknown).
using PeakShare = std::function<std::string(double flops, double seconds)>;

// After a profiled compute: the `top` node shapes that took the most time, summed over the
// nodes of one op, stage and shapes (e.g. the 42 3x3 256->256 convs at 144x80 of one head),
// as a Markdown table: where a backend loses its time.
void print_slowest_shapes(const dd::Backend& backend, const dd::Graph& g, const PeakShare& pct, int top);
