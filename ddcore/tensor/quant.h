// Half-precision conversions and the scalar reference (de)quantizers for every block type.
// Block layouts are byte-identical to ggml's (ggml-common.h), so GGUF tensors interoperate.
#pragma once
#include <cstdint>

#include "dtype.h"

namespace dd {

// IEEE half <-> float (round to nearest even; NaN/Inf preserved).
uint16_t fp32_to_fp16(float f);
float fp16_to_fp32(uint16_t h);
// bfloat16 <-> float (round to nearest even; NaN stays NaN).
uint16_t fp32_to_bf16(float f);
float bf16_to_fp32(uint16_t h);

constexpr int QK4_0 = 32, QK4_1 = 32, QK5_0 = 32, QK5_1 = 32, QK8_0 = 32;

#pragma pack(push, 1)
struct BlockQ4_0 { uint16_t d; uint8_t qs[QK4_0 / 2]; };               // x = d * (q - 8)
struct BlockQ4_1 { uint16_t d, m; uint8_t qs[QK4_1 / 2]; };            // x = d * q + m
struct BlockQ5_0 { uint16_t d; uint8_t qh[4]; uint8_t qs[QK5_0 / 2]; }; // x = d * (q - 16)
struct BlockQ5_1 { uint16_t d, m; uint8_t qh[4]; uint8_t qs[QK5_1 / 2]; }; // x = d * q + m
struct BlockQ8_0 { uint16_t d; int8_t qs[QK8_0]; };                   // x = d * q
#pragma pack(pop)
static_assert(sizeof(BlockQ4_0) == 18, "ggml layout");
static_assert(sizeof(BlockQ4_1) == 20, "ggml layout");
static_assert(sizeof(BlockQ5_0) == 22, "ggml layout");
static_assert(sizeof(BlockQ5_1) == 24, "ggml layout");
static_assert(sizeof(BlockQ8_0) == 34, "ggml layout");

// Convert n floats to type t (F32, F16, BF16 or a block type; n a multiple of the block size).
void quantize_row(DType t, const float* x, void* dst, int64_t n);
// Convert n elements of type t back to floats.
void dequantize_row(DType t, const void* src, float* y, int64_t n);

} // namespace dd
