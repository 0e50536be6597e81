// Deterministic random values for full-size benchmark models (dd-convert --random): every
// element is a pure function of (seed, tensor name, element index), so the file does not
// depend on thread count or write order. Scales keep activations finite through the whole
// network: weights uniform with std min(0.02, 1/sqrt(fan_in)), biases std 0.01, embeddings
// std 0.02, LayerNorm weight 1 / bias 0, LayerScale 0.1, the pixel-scale alpha 0.5.
#pragma once
#include <cstdint>

#include "layout.h"
#include "model/tensor_inventory.h"

namespace dd {

constexpr uint64_t kDefaultRandomSeed = 20250101;

FloatReader random_reader(const TensorSpec& spec, uint64_t seed);

} // namespace dd
