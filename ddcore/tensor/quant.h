// Half-precision conversions and the scalar reference (de)quantizers for every block type.
// Block layouts are byte-identical to ggml's (ggml-common.h), so GGUF tensors interoperate.
#pragma once
#include <cstdint>
#include <cstring>

#include "dtype.h"

namespace dd {

// IEEE half <-> float (round to nearest even; NaN/Inf preserved).
uint16_t fp32_to_fp16(float f);
float fp16_to_fp32(uint16_t h);
// bfloat16 <-> float (round to nearest even; NaN stays NaN). Inline: the CPU GEMM's bf16
// precision rounds every packed operand.
inline uint16_t fp32_to_bf16(float f) {
    uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    if ((u & 0x7fffffff) > 0x7f800000) return static_cast<uint16_t>((u >> 16) | 0x40); // quiet NaN
    // Adding 0x7fff plus the kept lsb rounds to nearest even; overflow carries into Inf.
    return static_cast<uint16_t>((u + 0x7fff + ((u >> 16) & 1)) >> 16);
}
inline float bf16_to_fp32(uint16_t h) {
    const uint32_t u = static_cast<uint32_t>(h) << 16;
    float f;
    std::memcpy(&f, &u, sizeof f);
    return f;
}
// f rounded to the nearest bfloat16, as a float.
inline float bf16_round(float f) { return bf16_to_fp32(fp32_to_bf16(f)); }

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

// K-quants: super-blocks of 256 elements split into sub-blocks that carry their own scale
// (and min), those scales quantized again against fp16 super-block scales.
constexpr int QK_K = 256;
constexpr int K_SCALE_SIZE = 12;

#pragma pack(push, 1)
// 8 sub-blocks of 32: x = d * sc_j * q - dmin * m_j, sc_j and m_j 6-bit, packed into
// scales[12] as ggml's get_scale_min_k4 reads them. qs: byte l of 32-byte group g holds
// element 64g + l (low nibble) and 64g + 32 + l (high nibble).
struct BlockQ4_K { uint16_t d, dmin; uint8_t scales[K_SCALE_SIZE]; uint8_t qs[QK_K / 2]; };
// As Q4_K with a fifth bit: bit 2g of qh[l] belongs to element 64g + l, bit 2g+1 to 64g + 32 + l.
struct BlockQ5_K { uint16_t d, dmin; uint8_t scales[K_SCALE_SIZE]; uint8_t qh[QK_K / 8]; uint8_t qs[QK_K / 2]; };
// 16 sub-blocks of 16: x = d * scales_j * (q - 32), q 6-bit: low 4 bits in ql, high 2 in qh.
struct BlockQ6_K { uint8_t ql[QK_K / 2]; uint8_t qh[QK_K / 4]; int8_t scales[QK_K / 16]; uint16_t d; };
#pragma pack(pop)
static_assert(sizeof(BlockQ4_K) == 144, "ggml layout");
static_assert(sizeof(BlockQ5_K) == 176, "ggml layout");
static_assert(sizeof(BlockQ6_K) == 210, "ggml layout");

// Convert n floats to type t (F32, F16, BF16 or a block type; n a multiple of the block size).
void quantize_row(DType t, const float* x, void* dst, int64_t n);
// Convert n elements of type t back to floats.
void dequantize_row(DType t, const void* src, float* y, int64_t n);

} // namespace dd
