// The K-quant reference (de)quantizers behind quantize_row / dequantize_row (quant.h).
// n is a multiple of QK_K (checked by the callers).
#pragma once
#include <cstdint>

#include "quant.h"

namespace dd {

void quantize_row_q4_k(const float* x, BlockQ4_K* y, int64_t n);
void quantize_row_q5_k(const float* x, BlockQ5_K* y, int64_t n);
void quantize_row_q6_k(const float* x, BlockQ6_K* y, int64_t n);

void dequantize_row_q4_k(const BlockQ4_K* x, float* y, int64_t n);
void dequantize_row_q5_k(const BlockQ5_K* x, float* y, int64_t n);
void dequantize_row_q6_k(const BlockQ6_K* x, float* y, int64_t n);

} // namespace dd
