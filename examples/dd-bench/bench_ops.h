#pragma once
#include <string>
#include <vector>

// `dd-bench ops`: GFLOP/s of the hot kernels at the real model's shapes.
int bench_ops(const std::vector<std::string>& args);
