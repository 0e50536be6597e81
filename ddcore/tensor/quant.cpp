// Scalar reference conversions. The block quantizers reproduce ggml's quantize_row_*_ref
// bit for bit (same max search, same scale, same truncating casts), so files we quantize
// hash the same as files written by ggml's tools.
#include "fp_strict.h"  // first: ggml's reference rounds a*b+c twice
#include "quant.h"

#include <cfloat>
#include <cmath>
#include <cstring>

#include "error.h"
#include "quant_k.h"

namespace dd {

namespace {

uint32_t bits_of(float f) {
    uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    return u;
}

float float_of(uint32_t u) {
    float f;
    std::memcpy(&f, &u, sizeof f);
    return f;
}

// Rounds m >> shift to nearest, ties to even (shift >= 1).
uint32_t shift_round_even(uint32_t m, int shift) {
    const uint32_t q = m >> shift;
    const uint32_t rem = m & ((1u << shift) - 1);
    const uint32_t half = 1u << (shift - 1);
    return (rem > half || (rem == half && (q & 1))) ? q + 1 : q;
}

} // namespace

uint16_t fp32_to_fp16(float f) {
    const uint32_t u = bits_of(f);
    const uint16_t sign = static_cast<uint16_t>((u >> 16) & 0x8000);
    const int exp = static_cast<int>((u >> 23) & 0xff);
    const uint32_t mant = u & 0x7fffff;

    if (exp == 0xff) {
        // Inf stays Inf; NaN keeps its top payload bits and is made quiet (as F16C does).
        if (mant == 0) return sign | 0x7c00;
        return static_cast<uint16_t>(sign | 0x7e00 | (mant >> 13));
    }
    const int e = exp - 127;
    if (e > 15) return sign | 0x7c00; // overflow
    if (e >= -14) {
        // Normal half. A rounding carry may ripple into the exponent; that is still the
        // right encoding, up to and including Inf for values >= 65520.
        const uint32_t h = (static_cast<uint32_t>(e + 15) << 10) | (mant >> 13);
        const uint32_t rem = mant & 0x1fff;
        const bool up = rem > 0x1000 || (rem == 0x1000 && (h & 1));
        return static_cast<uint16_t>(sign | (h + (up ? 1 : 0)));
    }
    // Below 2^-25 everything rounds to zero (exactly 2^-25 ties to the even zero too).
    if (e < -25) return sign;
    // Subnormal half: units of 2^-24. value = (mant|hidden) * 2^(e-23), so shift by -(e+1).
    // Rounding up to 0x400 yields the smallest normal, which is again the correct encoding.
    return static_cast<uint16_t>(sign | shift_round_even(mant | 0x800000, -(e + 1)));
}

float fp16_to_fp32(uint16_t h) {
    const uint32_t sign = static_cast<uint32_t>(h & 0x8000) << 16;
    const int exp = (h >> 10) & 0x1f;
    uint32_t mant = h & 0x3ff;

    if (exp == 0x1f) {
        // NaN comes out quiet (as F16C and ggml's table do); Inf has mant == 0.
        const uint32_t quiet = mant ? 0x400000 : 0;
        return float_of(sign | 0x7f800000 | quiet | (mant << 13));
    }
    if (exp != 0) return float_of(sign | (static_cast<uint32_t>(exp - 15 + 127) << 23) | (mant << 13));
    if (mant == 0) return float_of(sign);
    // Subnormal half: normalise into a float exponent.
    int e = -14;
    while (!(mant & 0x400)) {
        mant <<= 1;
        --e;
    }
    return float_of(sign | (static_cast<uint32_t>(e + 127) << 23) | ((mant & 0x3ff) << 13));
}

namespace {

// ggml casts q + 0.5 (always >= 0 for finite input) to an integer, truncating, then caps it.
// A non-finite product only arises when 1/d overflows (d then stores as fp16 zero anyway);
// it maps to 0, as the x86 conversion does in ggml's build.
int trunc_capped(float v, int cap) {
    if (!(v >= 0.0f && v < 2147483648.0f)) return 0;
    const int q = static_cast<int>(v);
    return q < cap ? q : cap;
}

// The element with the largest magnitude, sign kept; the first one wins a tie.
float signed_absmax(const float* x, int n) {
    float amax = 0.0f, max = 0.0f;
    for (int j = 0; j < n; ++j) {
        if (amax < std::fabs(x[j])) {
            amax = std::fabs(x[j]);
            max = x[j];
        }
    }
    return max;
}

void min_max(const float* x, int n, float* mn, float* mx) {
    *mn = FLT_MAX;
    *mx = -FLT_MAX;
    for (int j = 0; j < n; ++j) {
        if (x[j] < *mn) *mn = x[j];
        if (x[j] > *mx) *mx = x[j];
    }
}

// Q5 keeps the fifth bit of element j in bit j of a little-endian 32-bit word.
void store_qh(uint8_t* qh, uint32_t bits) {
    for (int k = 0; k < 4; ++k) qh[k] = static_cast<uint8_t>(bits >> (8 * k));
}

uint32_t load_qh(const uint8_t* qh) {
    return uint32_t(qh[0]) | uint32_t(qh[1]) << 8 | uint32_t(qh[2]) << 16 | uint32_t(qh[3]) << 24;
}

// In all 4/5-bit blocks byte j holds element j (low nibble) and element j+16 (high nibble).
constexpr int kHalf = 16;

void quantize_q4_0(const float* x, BlockQ4_0* y) {
    const float d = signed_absmax(x, QK4_0) / -8;
    const float id = d != 0.0f ? 1.0f / d : 0.0f;
    y->d = fp32_to_fp16(d);
    for (int j = 0; j < kHalf; ++j) {
        const int lo = trunc_capped(x[j] * id + 8.5f, 15);
        const int hi = trunc_capped(x[j + kHalf] * id + 8.5f, 15);
        y->qs[j] = static_cast<uint8_t>(lo | hi << 4);
    }
}

void quantize_q4_1(const float* x, BlockQ4_1* y) {
    float mn, mx;
    min_max(x, QK4_1, &mn, &mx);
    const float d = (mx - mn) / 15;
    const float id = d != 0.0f ? 1.0f / d : 0.0f;
    y->d = fp32_to_fp16(d);
    y->m = fp32_to_fp16(mn);
    for (int j = 0; j < kHalf; ++j) {
        const int lo = trunc_capped((x[j] - mn) * id + 0.5f, 15);
        const int hi = trunc_capped((x[j + kHalf] - mn) * id + 0.5f, 15);
        y->qs[j] = static_cast<uint8_t>(lo | hi << 4);
    }
}

void quantize_q5_0(const float* x, BlockQ5_0* y) {
    const float d = signed_absmax(x, QK5_0) / -16;
    const float id = d != 0.0f ? 1.0f / d : 0.0f;
    y->d = fp32_to_fp16(d);
    uint32_t qh = 0;
    for (int j = 0; j < kHalf; ++j) {
        const int lo = trunc_capped(x[j] * id + 16.5f, 31);
        const int hi = trunc_capped(x[j + kHalf] * id + 16.5f, 31);
        y->qs[j] = static_cast<uint8_t>((lo & 0xf) | (hi & 0xf) << 4);
        qh |= uint32_t(lo >> 4) << j | uint32_t(hi >> 4) << (j + kHalf);
    }
    store_qh(y->qh, qh);
}

void quantize_q5_1(const float* x, BlockQ5_1* y) {
    float mn, mx;
    min_max(x, QK5_1, &mn, &mx);
    const float d = (mx - mn) / 31;
    const float id = d != 0.0f ? 1.0f / d : 0.0f;
    y->d = fp32_to_fp16(d);
    y->m = fp32_to_fp16(mn);
    uint32_t qh = 0;
    for (int j = 0; j < kHalf; ++j) {
        // ggml has no explicit cap here; (max - min) * id + 0.5 never reaches 32.
        const int lo = trunc_capped((x[j] - mn) * id + 0.5f, 31);
        const int hi = trunc_capped((x[j + kHalf] - mn) * id + 0.5f, 31);
        y->qs[j] = static_cast<uint8_t>((lo & 0xf) | (hi & 0xf) << 4);
        qh |= uint32_t(lo >> 4) << j | uint32_t(hi >> 4) << (j + kHalf);
    }
    store_qh(y->qh, qh);
}

void quantize_q8_0(const float* x, BlockQ8_0* y) {
    float amax = 0.0f;
    for (int j = 0; j < QK8_0; ++j) {
        const float a = std::fabs(x[j]);
        amax = amax > a ? amax : a;
    }
    const float d = amax / 127;
    const float id = d != 0.0f ? 1.0f / d : 0.0f;
    y->d = fp32_to_fp16(d);
    for (int j = 0; j < QK8_0; ++j) {
        const float r = std::round(x[j] * id); // halves away from zero, like roundf
        y->qs[j] = std::isfinite(r) ? static_cast<int8_t>(r) : int8_t(0);
    }
}

void dequantize_q4_0(const BlockQ4_0* b, float* y) {
    const float d = fp16_to_fp32(b->d);
    for (int j = 0; j < kHalf; ++j) {
        y[j] = ((b->qs[j] & 0xf) - 8) * d;
        y[j + kHalf] = ((b->qs[j] >> 4) - 8) * d;
    }
}

void dequantize_q4_1(const BlockQ4_1* b, float* y) {
    const float d = fp16_to_fp32(b->d), m = fp16_to_fp32(b->m);
    for (int j = 0; j < kHalf; ++j) {
        y[j] = (b->qs[j] & 0xf) * d + m;
        y[j + kHalf] = (b->qs[j] >> 4) * d + m;
    }
}

void dequantize_q5_0(const BlockQ5_0* b, float* y) {
    const float d = fp16_to_fp32(b->d);
    const uint32_t qh = load_qh(b->qh);
    for (int j = 0; j < kHalf; ++j) {
        const int lo = (b->qs[j] & 0xf) | ((qh >> j) & 1) << 4;
        const int hi = (b->qs[j] >> 4) | ((qh >> (j + kHalf)) & 1) << 4;
        y[j] = (lo - 16) * d;
        y[j + kHalf] = (hi - 16) * d;
    }
}

void dequantize_q5_1(const BlockQ5_1* b, float* y) {
    const float d = fp16_to_fp32(b->d), m = fp16_to_fp32(b->m);
    const uint32_t qh = load_qh(b->qh);
    for (int j = 0; j < kHalf; ++j) {
        const int lo = (b->qs[j] & 0xf) | ((qh >> j) & 1) << 4;
        const int hi = (b->qs[j] >> 4) | ((qh >> (j + kHalf)) & 1) << 4;
        y[j] = lo * d + m;
        y[j + kHalf] = hi * d + m;
    }
}

void dequantize_q8_0(const BlockQ8_0* b, float* y) {
    const float d = fp16_to_fp32(b->d);
    for (int j = 0; j < QK8_0; ++j) y[j] = b->qs[j] * d;
}

} // namespace

void quantize_row(DType t, const float* x, void* dst, int64_t n) {
    dtype_row_bytes(t, n); // validates the type and that n fills whole blocks
    switch (t) {
    case DType::F32:
        if (n > 0) std::memcpy(dst, x, size_t(n) * sizeof(float));
        return;
    case DType::F16: {
        auto* y = static_cast<uint16_t*>(dst);
        for (int64_t i = 0; i < n; ++i) y[i] = fp32_to_fp16(x[i]);
        return;
    }
    case DType::BF16: {
        auto* y = static_cast<uint16_t*>(dst);
        for (int64_t i = 0; i < n; ++i) y[i] = fp32_to_bf16(x[i]);
        return;
    }
    case DType::I32:
        fail("cannot quantize floats to i32: i32 tensors hold indices and are only copied");
    case DType::Q4_0: {
        auto* y = static_cast<BlockQ4_0*>(dst);
        for (int64_t i = 0; i < n / QK4_0; ++i) quantize_q4_0(x + i * QK4_0, y + i);
        return;
    }
    case DType::Q4_1: {
        auto* y = static_cast<BlockQ4_1*>(dst);
        for (int64_t i = 0; i < n / QK4_1; ++i) quantize_q4_1(x + i * QK4_1, y + i);
        return;
    }
    case DType::Q5_0: {
        auto* y = static_cast<BlockQ5_0*>(dst);
        for (int64_t i = 0; i < n / QK5_0; ++i) quantize_q5_0(x + i * QK5_0, y + i);
        return;
    }
    case DType::Q5_1: {
        auto* y = static_cast<BlockQ5_1*>(dst);
        for (int64_t i = 0; i < n / QK5_1; ++i) quantize_q5_1(x + i * QK5_1, y + i);
        return;
    }
    case DType::Q8_0: {
        auto* y = static_cast<BlockQ8_0*>(dst);
        for (int64_t i = 0; i < n / QK8_0; ++i) quantize_q8_0(x + i * QK8_0, y + i);
        return;
    }
    case DType::Q4_K: return quantize_row_q4_k(x, static_cast<BlockQ4_K*>(dst), n);
    case DType::Q5_K: return quantize_row_q5_k(x, static_cast<BlockQ5_K*>(dst), n);
    case DType::Q6_K: return quantize_row_q6_k(x, static_cast<BlockQ6_K*>(dst), n);
    }
    fail("quantize_row: unhandled element type %s", dtype_name(t));
}

void dequantize_row(DType t, const void* src, float* y, int64_t n) {
    dtype_row_bytes(t, n);
    switch (t) {
    case DType::F32:
        if (n > 0) std::memcpy(y, src, size_t(n) * sizeof(float));
        return;
    case DType::F16: {
        const auto* x = static_cast<const uint16_t*>(src);
        for (int64_t i = 0; i < n; ++i) y[i] = fp16_to_fp32(x[i]);
        return;
    }
    case DType::BF16: {
        const auto* x = static_cast<const uint16_t*>(src);
        for (int64_t i = 0; i < n; ++i) y[i] = bf16_to_fp32(x[i]);
        return;
    }
    case DType::I32:
        fail("cannot dequantize i32 to floats: i32 tensors hold indices and are only copied");
    case DType::Q4_0: {
        const auto* x = static_cast<const BlockQ4_0*>(src);
        for (int64_t i = 0; i < n / QK4_0; ++i) dequantize_q4_0(x + i, y + i * QK4_0);
        return;
    }
    case DType::Q4_1: {
        const auto* x = static_cast<const BlockQ4_1*>(src);
        for (int64_t i = 0; i < n / QK4_1; ++i) dequantize_q4_1(x + i, y + i * QK4_1);
        return;
    }
    case DType::Q5_0: {
        const auto* x = static_cast<const BlockQ5_0*>(src);
        for (int64_t i = 0; i < n / QK5_0; ++i) dequantize_q5_0(x + i, y + i * QK5_0);
        return;
    }
    case DType::Q5_1: {
        const auto* x = static_cast<const BlockQ5_1*>(src);
        for (int64_t i = 0; i < n / QK5_1; ++i) dequantize_q5_1(x + i, y + i * QK5_1);
        return;
    }
    case DType::Q8_0: {
        const auto* x = static_cast<const BlockQ8_0*>(src);
        for (int64_t i = 0; i < n / QK8_0; ++i) dequantize_q8_0(x + i, y + i * QK8_0);
        return;
    }
    case DType::Q4_K: return dequantize_row_q4_k(static_cast<const BlockQ4_K*>(src), y, n);
    case DType::Q5_K: return dequantize_row_q5_k(static_cast<const BlockQ5_K*>(src), y, n);
    case DType::Q6_K: return dequantize_row_q6_k(static_cast<const BlockQ6_K*>(src), y, n);
    }
    fail("dequantize_row: unhandled element type %s", dtype_name(t));
}

} // namespace dd
