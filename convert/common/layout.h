// How an upstream (PyTorch) tensor is laid out in GGUF. GGUF lists dimensions innermost first
// (ne[0] contiguous), so for most tensors the bytes keep their order and ne is the reversed
// PyTorch shape:
//   Linear (out, in)            -> ne {in, out}
//   Conv2d (out, in, kh, kw)    -> ne {kw, kh, in, out}
//   1-D (C)                     -> ne {C}
//   0-d scalar ()               -> ne {1}
//   Embedding (1, 1, D) / (1, 2, D) / (1, 1370, D): leading 1 dims dropped -> ne {D} / {D, 2} / {D, 1370}
// One exception, where the data is reordered:
//   ConvTranspose2d (in, out, k, k) -> ne {in, k, k, out}: out*k*k rows of `in` elements,
//   row (co*k + a)*k + b holding W[:, co, a, b] (the layout conv_transpose2d_kxk reads).
#pragma once
#include <cstdint>
#include <functional>
#include <vector>

#include "model/tensor_inventory.h"

namespace dd {

struct SafetensorsTensor;

// Fills out[0, n) with elements [first, first + n) of a tensor in GGUF element order.
using FloatReader = std::function<void(int64_t first, int64_t n, float* out)>;

// Reads a safetensors tensor in GGUF order, applying the kind's transform. The tensor must
// outlive the reader.
FloatReader source_reader(TensorKind kind, const SafetensorsTensor& t);

// The ConvTranspose2d reorder on a whole (in, out, k, k) float array.
std::vector<float> transpose_conv_t(const float* w, int64_t cin, int64_t cout, int64_t k);

} // namespace dd
