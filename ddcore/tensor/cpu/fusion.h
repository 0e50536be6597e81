// The CPU backend's use of graph-level fusion (../fusion.h): a Linear or Conv2d whose weights
// the f32 GEMM reads (F32, F16, BF16; block-quantized ones may take the int8 kernels, which have
// no epilogue) runs its chain tile by tile, after each tile's last k block (kernels.h, Epilogue).
#pragma once
#include <vector>

#include "../fusion.h"
#include "kernels.h"

namespace dd::cpu {

// order: the schedule (each node after its sources).
Fusions find_fusions(const std::vector<Tensor*>& order, size_t n_tensors);

// The epilogue of producer t's chain, once storage is assigned (t->data and the operands').
Epilogue make_epilogue(const Tensor* t, const std::vector<Tensor*>& chain);

} // namespace dd::cpu
