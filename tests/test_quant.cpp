// Element types, fp16/bf16 conversion and the reference block quantizers (K-quants:
// test_quant_k.cpp).
// The golden hashes below (64-bit FNV-1a, ddtest::fnv1a) are of the bytes gguf-py 0.19.0's
// quantizers (ggml's own Python port, checked against ggml-quants.c upstream) make of the same
// generated input, so a change that breaks byte compatibility with ggml fails here.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "quant_test_util.h"
#include "tensor/dtype.h"
#include "tensor/error.h"
#include "tensor/quant.h"
#include "test_util.h"

using namespace dd;
using namespace ddtest;

namespace {

uint32_t bits(float f) {
    uint32_t u;
    std::memcpy(&u, &f, 4);
    return u;
}

float from_bits(uint32_t u) {
    float f;
    std::memcpy(&f, &u, 4);
    return f;
}

const DType kBlockTypes[] = {DType::Q4_0, DType::Q4_1, DType::Q5_0, DType::Q5_1, DType::Q8_0};

} // namespace

// ---- dtype table -------------------------------------------------------------------------

TEST_CASE("dtype traits match ggml's type table") {
    struct Row { DType t; const char* name; int64_t bs; size_t bytes; bool q; uint32_t id; };
    const Row rows[] = {
        {DType::F32, "f32", 1, 4, false, 0},    {DType::F16, "f16", 1, 2, false, 1},
        {DType::Q4_0, "q4_0", 32, 18, true, 2}, {DType::Q4_1, "q4_1", 32, 20, true, 3},
        {DType::Q5_0, "q5_0", 32, 22, true, 6}, {DType::Q5_1, "q5_1", 32, 24, true, 7},
        {DType::Q8_0, "q8_0", 32, 34, true, 8}, {DType::I32, "i32", 1, 4, false, 26},
        {DType::BF16, "bf16", 1, 2, false, 30},
        {DType::Q4_K, "q4_k", 256, 144, true, 12}, {DType::Q5_K, "q5_k", 256, 176, true, 13},
        {DType::Q6_K, "q6_k", 256, 210, true, 14},
    };
    for (const Row& r : rows) {
        CAPTURE(r.name);
        const DTypeTraits& tr = dtype_traits(r.t);
        CHECK(std::string(tr.name) == r.name);
        CHECK(std::string(dtype_name(r.t)) == r.name);
        CHECK(tr.block_size == r.bs);
        CHECK(tr.block_bytes == r.bytes);
        CHECK(tr.quantized == r.q);
        CHECK(static_cast<uint32_t>(r.t) == r.id);
        CHECK(dtype_is_known(r.id));
        DType parsed = DType::F32;
        CHECK(dtype_from_name(r.name, &parsed));
        CHECK(parsed == r.t);
    }
}

TEST_CASE("unknown dtypes are rejected") {
    for (uint32_t id : {4u, 5u, 9u, 10u, 11u, 15u, 25u, 27u, 31u, 1000u}) CHECK_FALSE(dtype_is_known(id));
    CHECK_THROWS_WITH_AS(dtype_traits(static_cast<DType>(5)), "unknown element type id 5", dd::Error);
    CHECK_THROWS_AS(dtype_name(static_cast<DType>(99)), dd::Error);
    DType t = DType::Q8_0;
    for (const char* bad : {"", "F32", "Q4_0", "q4_2", "q8", "float", "f32 "}) {
        CAPTURE(bad);
        CHECK_FALSE(dtype_from_name(bad, &t));
    }
    CHECK(t == DType::Q8_0); // untouched on failure
    // ggml's own spelling of the K-quants is accepted; other capitalisations are not.
    CHECK(dtype_from_name("q4_K", &t));
    CHECK(t == DType::Q4_K);
    CHECK(dtype_from_name("q6_K", &t));
    CHECK(t == DType::Q6_K);
    CHECK_FALSE(dtype_from_name("Q4_K", &t));
    CHECK_FALSE(dtype_from_name("q3_k", &t));
}

TEST_CASE("dtype_row_bytes") {
    CHECK(dtype_row_bytes(DType::F32, 0) == 0);
    CHECK(dtype_row_bytes(DType::F32, 7) == 28);
    CHECK(dtype_row_bytes(DType::F16, 3) == 6);
    CHECK(dtype_row_bytes(DType::BF16, 5) == 10);
    CHECK(dtype_row_bytes(DType::I32, 2) == 8);
    CHECK(dtype_row_bytes(DType::Q4_0, 64) == 36);
    CHECK(dtype_row_bytes(DType::Q4_1, 32) == 20);
    CHECK(dtype_row_bytes(DType::Q5_0, 96) == 66);
    CHECK(dtype_row_bytes(DType::Q5_1, 32) == 24);
    CHECK(dtype_row_bytes(DType::Q8_0, 4096) == 128 * 34);
    CHECK(dtype_row_bytes(DType::Q4_K, 256) == 144);
    CHECK(dtype_row_bytes(DType::Q5_K, 1024) == 4 * 176);
    CHECK(dtype_row_bytes(DType::Q6_K, 4096) == 16 * 210);
    CHECK_THROWS_WITH_AS(dtype_row_bytes(DType::Q4_K, 384),
                         "row of 384 elements is not a multiple of the q4_k block size 256", dd::Error);
    CHECK_THROWS_WITH_AS(dtype_row_bytes(DType::Q4_0, 33),
                         "row of 33 elements is not a multiple of the q4_0 block size 32", dd::Error);
    CHECK_THROWS_WITH_AS(dtype_row_bytes(DType::Q8_0, 16),
                         "row of 16 elements is not a multiple of the q8_0 block size 32", dd::Error);
    CHECK_THROWS_WITH_AS(dtype_row_bytes(DType::F16, -1), "row length -1 is negative", dd::Error);
    CHECK_THROWS_WITH_AS(dtype_row_bytes(static_cast<DType>(4), 32), "unknown element type id 4",
                         dd::Error);
}

// ---- fp16 --------------------------------------------------------------------------------

TEST_CASE("fp16: every bit pattern survives half -> float -> half") {
    int nan_count = 0;
    for (uint32_t h = 0; h < 65536; ++h) {
        const float f = fp16_to_fp32(uint16_t(h));
        const bool is_nan = (h & 0x7c00) == 0x7c00 && (h & 0x3ff) != 0;
        if (is_nan) {
            ++nan_count;
            REQUIRE(std::isnan(f));
            REQUIRE(std::signbit(f) == bool(h & 0x8000));
            const uint16_t back = fp32_to_fp16(f);
            REQUIRE((back & 0x7c00) == 0x7c00);
            REQUIRE((back & 0x3ff) != 0);
        } else {
            REQUIRE(fp32_to_fp16(f) == h);
        }
    }
    CHECK(nan_count == 2 * 1023);
}

TEST_CASE("fp16: known values") {
    CHECK(fp32_to_fp16(1.0f) == 0x3c00);
    CHECK(fp32_to_fp16(-2.0f) == 0xc000);
    CHECK(fp32_to_fp16(0.5f) == 0x3800);
    CHECK(fp32_to_fp16(0.0f) == 0x0000);
    CHECK(fp32_to_fp16(-0.0f) == 0x8000);
    CHECK(fp32_to_fp16(65504.0f) == 0x7bff); // largest finite
    CHECK(fp32_to_fp16(-65504.0f) == 0xfbff);
    CHECK(fp32_to_fp16(65519.0f) == 0x7bff); // below the midpoint to Inf
    CHECK(fp32_to_fp16(65520.0f) == 0x7c00); // the midpoint ties to the even "next", Inf
    CHECK(fp32_to_fp16(1e10f) == 0x7c00);
    CHECK(fp32_to_fp16(std::numeric_limits<float>::infinity()) == 0x7c00);
    CHECK(fp32_to_fp16(-std::numeric_limits<float>::infinity()) == 0xfc00);
    CHECK(fp32_to_fp16(std::ldexp(1.0f, -14)) == 0x0400); // smallest normal
    CHECK(fp32_to_fp16(std::ldexp(1.0f, -24)) == 0x0001); // smallest subnormal
    CHECK(fp32_to_fp16(1023 * std::ldexp(1.0f, -24)) == 0x03ff); // largest subnormal
    CHECK(fp32_to_fp16(std::ldexp(1.0f, -25)) == 0x0000); // tie between 0 and 2^-24 -> even 0
    CHECK(fp32_to_fp16(std::nextafter(std::ldexp(1.0f, -25), 1.0f)) == 0x0001);
    CHECK(fp32_to_fp16(3 * std::ldexp(1.0f, -25)) == 0x0002); // 1.5 ulp ties up to even 2
    CHECK(fp32_to_fp16(5 * std::ldexp(1.0f, -25)) == 0x0002); // 2.5 ulp ties down to even 2
    CHECK(fp32_to_fp16(2047 * std::ldexp(1.0f, -25)) == 0x0400); // rounds out of subnormals
    CHECK(fp32_to_fp16(std::ldexp(1.0f, -30)) == 0x0000);
    CHECK(fp32_to_fp16(-std::ldexp(1.0f, -30)) == 0x8000);
    CHECK(fp32_to_fp16(from_bits(0x00000001)) == 0x0000); // float subnormal
    CHECK(fp32_to_fp16(1.0f + std::ldexp(1.0f, -11)) == 0x3c00);     // tie -> even (down)
    CHECK(fp32_to_fp16(1.0f + 3 * std::ldexp(1.0f, -11)) == 0x3c02); // tie -> even (up)
    CHECK(fp32_to_fp16(1.0f + std::ldexp(1.0f, -11) + std::ldexp(1.0f, -20)) == 0x3c01);
    CHECK(fp32_to_fp16(0.1f) == 0x2e66);
    CHECK(fp32_to_fp16(3.14159265f) == 0x4248);

    CHECK(fp16_to_fp32(0x3c00) == 1.0f);
    CHECK(fp16_to_fp32(0x7bff) == 65504.0f);
    CHECK(fp16_to_fp32(0x0001) == std::ldexp(1.0f, -24));
    CHECK(fp16_to_fp32(0x03ff) == 1023 * std::ldexp(1.0f, -24));
    CHECK(fp16_to_fp32(0x8000) == 0.0f);
    CHECK(std::signbit(fp16_to_fp32(0x8000)));
    CHECK(fp16_to_fp32(0x7c00) == std::numeric_limits<float>::infinity());
    CHECK(fp16_to_fp32(0xfc00) == -std::numeric_limits<float>::infinity());
    CHECK(std::isnan(fp16_to_fp32(0x7e00)));
    CHECK(std::isnan(fp16_to_fp32(0x7c01))); // signalling half NaN
    CHECK((bits(fp16_to_fp32(0x7c01)) & 0x400000) != 0); // ... comes out quiet
}

TEST_CASE("fp16: NaN stays NaN and keeps its sign") {
    const float qnan = std::numeric_limits<float>::quiet_NaN();
    const uint16_t h = fp32_to_fp16(qnan);
    CHECK((h & 0x7c00) == 0x7c00);
    CHECK((h & 0x3ff) != 0);
    CHECK((fp32_to_fp16(-qnan) & 0x8000) == 0x8000);
    // A NaN whose payload lives only in the low bits must not collapse into Inf.
    const uint16_t low = fp32_to_fp16(from_bits(0x7f800001));
    CHECK((low & 0x7c00) == 0x7c00);
    CHECK((low & 0x3ff) != 0);
}

TEST_CASE("fp16: every rounding boundary rounds to nearest, ties to even") {
    // Between each pair of adjacent finite halves, the exact midpoint is a float; it must go
    // to the even neighbour and the floats either side of it to the nearer neighbour.
    for (uint32_t h = 0; h < 0x7bff; ++h) {
        const float lo = fp16_to_fp32(uint16_t(h)), hi = fp16_to_fp32(uint16_t(h + 1));
        const float mid = lo + (hi - lo) / 2;
        REQUIRE(mid > lo);
        REQUIRE(mid < hi);
        const uint16_t even = (h & 1) ? uint16_t(h + 1) : uint16_t(h);
        REQUIRE(fp32_to_fp16(mid) == even);
        REQUIRE(fp32_to_fp16(std::nextafter(mid, 0.0f)) == h);
        REQUIRE(fp32_to_fp16(std::nextafter(mid, 1e9f)) == h + 1);
        REQUIRE(fp32_to_fp16(-mid) == (even | 0x8000));
    }
}

// ---- bf16 --------------------------------------------------------------------------------

TEST_CASE("bf16: every non-NaN bit pattern survives bf16 -> float -> bf16") {
    for (uint32_t h = 0; h < 65536; ++h) {
        const float f = bf16_to_fp32(uint16_t(h));
        REQUIRE(bits(f) == h << 16);
        if (std::isnan(f)) {
            const uint16_t back = fp32_to_bf16(f);
            REQUIRE((back & 0x7f80) == 0x7f80);
            REQUIRE((back & 0x7f) != 0);
            REQUIRE((back & 0x40) != 0); // quiet
        } else {
            REQUIRE(fp32_to_bf16(f) == h);
        }
    }
}

TEST_CASE("bf16: rounding") {
    CHECK(fp32_to_bf16(1.0f) == 0x3f80);
    CHECK(fp32_to_bf16(-1.0f) == 0xbf80);
    CHECK(fp32_to_bf16(1.0f + std::ldexp(1.0f, -8)) == 0x3f80);     // tie -> even (down)
    CHECK(fp32_to_bf16(1.0f + 3 * std::ldexp(1.0f, -8)) == 0x3f82); // tie -> even (up)
    CHECK(fp32_to_bf16(1.0f + std::ldexp(1.0f, -8) + std::ldexp(1.0f, -20)) == 0x3f81);
    CHECK(fp32_to_bf16(1.0f + std::ldexp(1.0f, -8) - std::ldexp(1.0f, -20)) == 0x3f80);
    CHECK(fp32_to_bf16(3.14159265f) == 0x4049);
    CHECK(fp32_to_bf16(std::numeric_limits<float>::max()) == 0x7f80); // rounds up to Inf
    CHECK(fp32_to_bf16(from_bits(0x7f7f7fff)) == 0x7f7f);             // just below: largest finite
    CHECK(fp32_to_bf16(std::numeric_limits<float>::infinity()) == 0x7f80);
    CHECK(fp32_to_bf16(-std::numeric_limits<float>::infinity()) == 0xff80);
    CHECK(fp32_to_bf16(-0.0f) == 0x8000);
    CHECK(fp32_to_bf16(from_bits(0x00018000)) == 0x0002); // subnormals kept, tie -> even
    CHECK(fp32_to_bf16(from_bits(0x00008000)) == 0x0000);
    // NaN: quiet, sign kept, never turned into Inf even with a low-bits-only payload.
    CHECK(fp32_to_bf16(from_bits(0x7f800001)) == 0x7fc0);
    CHECK(fp32_to_bf16(from_bits(0xffc00000)) == 0xffc0);
    CHECK(bf16_to_fp32(0x4049) == 3.140625f);
}

// ---- plain rows --------------------------------------------------------------------------

TEST_CASE("plain rows convert element by element") {
    const std::vector<float> x = {1.0f, -2.5f, 65504.0f, 1e-8f, 0.1f, -0.0f, 3.0e38f};
    const int64_t n = int64_t(x.size());

    std::vector<float> y(x.size());
    quantize_row(DType::F32, x.data(), y.data(), n);
    CHECK(std::memcmp(x.data(), y.data(), x.size() * 4) == 0);
    std::vector<float> z(x.size());
    dequantize_row(DType::F32, y.data(), z.data(), n);
    CHECK(std::memcmp(x.data(), z.data(), x.size() * 4) == 0);

    for (DType t : {DType::F16, DType::BF16}) {
        CAPTURE(std::string(dtype_name(t)));
        std::vector<uint16_t> h(x.size());
        quantize_row(t, x.data(), h.data(), n);
        dequantize_row(t, h.data(), z.data(), n);
        for (size_t i = 0; i < x.size(); ++i) {
            const uint16_t want = t == DType::F16 ? fp32_to_fp16(x[i]) : fp32_to_bf16(x[i]);
            CHECK(h[i] == want);
            CHECK(bits(z[i]) == bits(t == DType::F16 ? fp16_to_fp32(want) : bf16_to_fp32(want)));
        }
    }

    const int32_t ids[2] = {1, 2};
    float out[2];
    CHECK_THROWS_AS(quantize_row(DType::I32, x.data(), out, 2), dd::Error);
    CHECK_THROWS_AS(dequantize_row(DType::I32, ids, out, 2), dd::Error);
}

// ---- block types: layout pinned by hand-made blocks --------------------------------------

TEST_CASE("q4_0 layout: low nibbles hold elements 0..15, high nibbles 16..31") {
    // max |x| is x[0] = -8, so d = 1 and q = x + 8 exactly.
    std::vector<float> x(32);
    for (int j = 0; j < 16; ++j) x[j] = float(j - 8);       // q = j
    for (int j = 16; j < 32; ++j) x[j] = float(7 - (j - 16)); // q = 15 - (j - 16)
    BlockQ4_0 b;
    quantize_row(DType::Q4_0, x.data(), &b, 32);
    CHECK(b.d == 0x3c00);
    for (int j = 0; j < 16; ++j) CHECK(b.qs[j] == uint8_t(j | (15 - j) << 4));
    CHECK(round_trip(DType::Q4_0, x) == x);

    // Dequantize a block written by hand.
    BlockQ4_0 h{};
    h.d = fp32_to_fp16(0.5f);
    h.qs[0] = 0x1f; // element 0: q = 15 -> 3.5, element 16: q = 1 -> -3.5
    h.qs[15] = 0x80; // element 15: q = 0 -> -4, element 31: q = 8 -> 0
    float y[32];
    dequantize_row(DType::Q4_0, &h, y, 32);
    CHECK(y[0] == 3.5f);
    CHECK(y[16] == -3.5f);
    CHECK(y[15] == -4.0f);
    CHECK(y[31] == 0.0f);
    CHECK(y[1] == -4.0f); // qs[1] = 0: both nibbles q = 0
    CHECK(y[17] == -4.0f);
}

TEST_CASE("q4_0 keeps the sign of the largest element; the opposite end clips at 7") {
    std::vector<float> x(32, 0.0f);
    x[0] = 8.0f; // positive max -> d = -1
    x[1] = -8.0f; // same magnitude, later: does not win; maps to q = 16 -> capped at 15
    x[2] = 3.0f;
    BlockQ4_0 b;
    quantize_row(DType::Q4_0, x.data(), &b, 32);
    CHECK(b.d == 0xbc00); // -1.0
    CHECK((b.qs[0] & 0xf) == 0);  // 8 * -1 + 8.5 = 0.5 -> 0
    CHECK((b.qs[1] & 0xf) == 15); // -8 * -1 + 8.5 = 16.5 -> 16 -> 15
    CHECK((b.qs[2] & 0xf) == 5);  // -3 + 8.5 = 5.5 -> 5
    const std::vector<float> y = round_trip(DType::Q4_0, x);
    CHECK(y[0] == 8.0f);
    CHECK(y[1] == -7.0f);
    CHECK(y[2] == 3.0f);
}

TEST_CASE("q4_1 layout: d and min in fp16, q = round((x - min) / d)") {
    std::vector<float> x(32);
    const int q[32] = {0, 15, 1, 14, 2, 13, 3, 12, 4, 11, 5, 10, 6, 9, 7, 8,
                       8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15, 0};
    for (int j = 0; j < 32; ++j) x[j] = 1.0f + 0.5f * q[j]; // min 1, max 8.5 -> d = 0.5
    BlockQ4_1 b;
    quantize_row(DType::Q4_1, x.data(), &b, 32);
    CHECK(b.d == 0x3800);
    CHECK(b.m == 0x3c00);
    for (int j = 0; j < 16; ++j) CHECK(b.qs[j] == uint8_t(q[j] | q[j + 16] << 4));
    CHECK(round_trip(DType::Q4_1, x) == x);

    BlockQ4_1 h{};
    h.d = fp32_to_fp16(0.25f);
    h.m = fp32_to_fp16(-1.0f);
    h.qs[3] = 0xa5; // element 3: q = 5 -> 0.25, element 19: q = 10 -> 1.5
    float y[32];
    dequantize_row(DType::Q4_1, &h, y, 32);
    CHECK(y[3] == 0.25f);
    CHECK(y[19] == 1.5f);
    CHECK(y[0] == -1.0f);
}

TEST_CASE("q5_0 layout: fifth bit of element j is bit j of the little-endian qh word") {
    // q_j = 7j mod 32 hits every value once; q = 0 at j = 0 gives max = -16 and d = 1.
    std::vector<float> x(32);
    for (int j = 0; j < 32; ++j) x[j] = float((7 * j) % 32 - 16);
    BlockQ5_0 b;
    quantize_row(DType::Q5_0, x.data(), &b, 32);
    CHECK(b.d == 0x3c00);
    // Elements with q >= 16: j = 3,4,7 | 8,9,12,13 | 16,17,18,21,22 | 26,27,30,31.
    const uint8_t qh[4] = {0x98, 0x33, 0x67, 0xcc};
    CHECK(std::memcmp(b.qh, qh, 4) == 0);
    CHECK(b.qs[0] == 0x00); // q0 = 0, q16 = 112 % 32 = 16 -> low nibble 0
    CHECK(b.qs[1] == 0x77); // q1 = 7, q17 = 119 % 32 = 23 -> low nibble 7
    CHECK(b.qs[5] == 0x33); // q5 = 35 % 32 = 3, q21 = 147 % 32 = 19 -> 3
    CHECK(round_trip(DType::Q5_0, x) == x);

    BlockQ5_0 h{};
    h.d = fp32_to_fp16(2.0f);
    h.qh[0] = 0x01; // element 0 gets bit 4
    h.qh[3] = 0x80; // element 31 gets bit 4
    h.qs[0] = 0x0f; // element 0: q = 31 -> 30; element 16: q = 0 -> -32
    h.qs[15] = 0x30; // element 15: q = 0 -> -32; element 31: q = 16 + 3 = 19 -> 6
    float y[32];
    dequantize_row(DType::Q5_0, &h, y, 32);
    CHECK(y[0] == 30.0f);
    CHECK(y[16] == -32.0f);
    CHECK(y[15] == -32.0f);
    CHECK(y[31] == 6.0f);
}

TEST_CASE("q5_1 layout") {
    std::vector<float> x(32);
    for (int j = 0; j < 32; ++j) x[j] = -2.0f + 0.25f * float((11 * j) % 32); // d = 0.25
    BlockQ5_1 b;
    quantize_row(DType::Q5_1, x.data(), &b, 32);
    CHECK(b.d == 0x3400); // 0.25
    CHECK(b.m == 0xc000); // -2
    uint32_t want_qh = 0;
    for (int j = 0; j < 32; ++j) want_qh |= uint32_t(((11 * j) % 32) >> 4) << j;
    const uint8_t qh[4] = {uint8_t(want_qh), uint8_t(want_qh >> 8), uint8_t(want_qh >> 16),
                           uint8_t(want_qh >> 24)};
    CHECK(std::memcmp(b.qh, qh, 4) == 0);
    CHECK(want_qh == 0xb6db4924U); // the hand-checked word for q_j = 11j mod 32
    for (int j = 0; j < 16; ++j)
        CHECK(b.qs[j] == uint8_t(((11 * j) % 32 & 15) | ((11 * (j + 16)) % 32 & 15) << 4));
    CHECK(round_trip(DType::Q5_1, x) == x);

    BlockQ5_1 h{};
    h.d = fp32_to_fp16(1.0f);
    h.m = fp32_to_fp16(10.0f);
    h.qh[2] = 0x04; // element 18 gets bit 4
    h.qs[2] = 0x9f; // element 2: q = 15 -> 25; element 18: q = 16 + 9 = 25 -> 35
    float y[32];
    dequantize_row(DType::Q5_1, &h, y, 32);
    CHECK(y[2] == 25.0f);
    CHECK(y[18] == 35.0f);
    CHECK(y[0] == 10.0f);
}

TEST_CASE("q8_0 layout: d = amax / 127, q = roundf(x / d), halves away from zero") {
    std::vector<float> x(32, 0.0f);
    x[0] = 127.0f; // d = 1
    x[1] = 2.5f;
    x[2] = -2.5f;
    x[3] = 3.5f;
    x[4] = -0.4f;
    x[31] = -127.0f;
    BlockQ8_0 b;
    quantize_row(DType::Q8_0, x.data(), &b, 32);
    CHECK(b.d == 0x3c00);
    CHECK(b.qs[0] == 127);
    CHECK(b.qs[1] == 3);  // not banker's 2
    CHECK(b.qs[2] == -3);
    CHECK(b.qs[3] == 4);
    CHECK(b.qs[4] == 0);
    CHECK(b.qs[31] == -127);

    BlockQ8_0 h{};
    h.d = fp32_to_fp16(0.5f);
    h.qs[7] = -128; // representable on disk even though the quantizer never writes it
    h.qs[8] = 5;
    float y[32];
    dequantize_row(DType::Q8_0, &h, y, 32);
    CHECK(y[7] == -64.0f);
    CHECK(y[8] == 2.5f);
}

// ---- block types: properties over every type --------------------------------------------

TEST_CASE("all-zero block encodes the type's zero and decodes to exact zeros") {
    const std::vector<float> x(64, 0.0f);
    for (DType t : kBlockTypes) {
        CAPTURE(std::string(dtype_name(t)));
        const std::vector<uint8_t> q = quantize(t, x);
        std::vector<uint8_t> want(q.size(), 0);
        // Symmetric types store the zero point as q = 8 / 16, which is not all-zero bits.
        for (size_t blk = 0; blk < 2; ++blk) {
            uint8_t* w = &want[blk * dtype_traits(t).block_bytes];
            // d = 0 / -8 is -0.0, as in ggml: the scale's sign bit is set.
            if (t == DType::Q4_0 || t == DType::Q5_0) w[1] = 0x80;
            if (t == DType::Q4_0) std::memset(w + 2, 0x88, 16);
            if (t == DType::Q5_0) std::memset(w + 2, 0xff, 4); // qh; qs low nibbles are 0
        }
        CHECK(q == want);
        for (float v : dequantize(t, q, x.size())) CHECK(v == 0.0f);
    }
}

TEST_CASE("constant block round-trips exactly through the types with a min") {
    const std::vector<float> x(32, 0.375f);
    for (DType t : {DType::Q4_1, DType::Q5_1}) {
        CAPTURE(std::string(dtype_name(t)));
        CHECK(round_trip(t, x) == x);
    }
}

TEST_CASE("one huge value: it survives, the small ones collapse toward zero / min") {
    Lcg r{7};
    std::vector<float> x(32);
    for (float& v : x) v = r.uniform();
    x[9] = -30000.0f;
    for (DType t : kBlockTypes) {
        CAPTURE(std::string(dtype_name(t)));
        const std::vector<float> y = round_trip(t, x);
        CHECK(std::isfinite(y[9]));
        CHECK(std::fabs(y[9] - x[9]) <= 30000.0f * 2.0f / 2048); // only the fp16 rounding of d
        const bool has_min = t == DType::Q4_1 || t == DType::Q5_1;
        const float d = std::fabs(fp16_to_fp32(*reinterpret_cast<const uint16_t*>(quantize(t, x).data())));
        CHECK(d >= 30000.0f / 127 * 0.99f);
        for (int j = 0; j < 32; ++j) {
            if (j == 9) continue;
            // |d| >= 30000 / 127, so every |x| < 1 is within d/2 of the zero point (or of the
            // grid point next to 0 for the types with a min).
            if (!has_min) CHECK(y[j] == 0.0f);
            CHECK(std::fabs(y[j] - x[j]) <= 0.6f * d);
        }
    }
}

TEST_CASE("random round trip stays within the derived per-block bound") {
    // Quantization picks the nearest grid point, so |x - x_q| <= |d| / 2 with d unrounded.
    // Dequantization uses d' = fp16(d) and m' = fp16(min), which adds |q - z| |d - d'| and
    // |min - m'|. With e(v) = |v - fp16(v)| (<= |v| 2^-11 for normal halves, <= 2^-25 below):
    //   |x - x'| <= |d| / 2 + qmax e(d) + e(min)   (+ float rounding slack)
    // with qmax = 8, 15, 16, 31, 127 for q4_0, q4_1, q5_0, q5_1, q8_0.
    // Exception: q4_0/q5_0 put the signed max at -z (z = 8, 16) and cap the far end at z - 1,
    // so a value of the other sign with x / d >= z - 1/2 is off by up to |d| (1 + qmax 2^-11).
    auto fp16_err = [](float v) { return std::fabs(double(v) - fp16_to_fp32(fp32_to_fp16(v))); };
    Lcg r{2024};
    const int nblocks = 512;
    std::vector<float> x(size_t(nblocks) * 32);
    for (int b = 0; b < nblocks; ++b) {
        const float scale = std::ldexp(1.0f, b % 17 - 8);
        const float offset = (b % 3 == 0) ? 2 * scale : 0.0f;
        for (int j = 0; j < 32; ++j) x[size_t(b) * 32 + j] = r.uniform() * scale + offset;
    }
    for (DType t : kBlockTypes) {
        CAPTURE(std::string(dtype_name(t)));
        const std::vector<float> y = round_trip(t, x);
        double worst_ratio = 0;
        int clipped = 0;
        for (int b = 0; b < nblocks; ++b) {
            const float* xb = &x[size_t(b) * 32];
            float mn = xb[0], mx = xb[0], smax = 0;
            for (int j = 0; j < 32; ++j) {
                mn = std::fmin(mn, xb[j]);
                mx = std::fmax(mx, xb[j]);
                if (std::fabs(xb[j]) > std::fabs(smax)) smax = xb[j];
            }
            float d, m = 0;
            double qmax, z = 0; // z: zero point of the symmetric types
            switch (t) {
            case DType::Q4_0: d = smax / -8.0f; qmax = 8; z = 8; break;
            case DType::Q4_1: d = (mx - mn) / 15.0f; qmax = 15; m = mn; break;
            case DType::Q5_0: d = smax / -16.0f; qmax = 16; z = 16; break;
            case DType::Q5_1: d = (mx - mn) / 31.0f; qmax = 31; m = mn; break;
            default: d = std::fabs(smax) / 127.0f; qmax = 127; break;
            }
            for (int j = 0; j < 32; ++j) {
                const bool clip = z > 0 && double(xb[j]) / d >= z - 0.5;
                clipped += clip;
                const double step = clip ? 1.0 : 0.5;
                const double bound = std::fabs(d) * step + qmax * fp16_err(d) + fp16_err(m);
                const double err = std::fabs(double(xb[j]) - y[size_t(b) * 32 + j]);
                REQUIRE(err <= bound * (1 + 1e-5) + 1e-30);
                if (!clip) worst_ratio = std::fmax(worst_ratio, err / bound);
            }
        }
        CHECK(worst_ratio > 0.9); // the bound is tight: real errors come close to it
        if (t == DType::Q4_0 || t == DType::Q5_0) CHECK(clipped > 0); // the far end was hit
    }
}

TEST_CASE("a row quantizes block by block") {
    Lcg r{99};
    std::vector<float> x(96);
    for (float& v : x) v = r.uniform() * 3;
    for (DType t : kBlockTypes) {
        CAPTURE(std::string(dtype_name(t)));
        const std::vector<uint8_t> row = quantize(t, x);
        const size_t bb = dtype_traits(t).block_bytes;
        for (int b = 0; b < 3; ++b) {
            const std::vector<float> one(x.begin() + b * 32, x.begin() + (b + 1) * 32);
            CHECK(std::memcmp(quantize(t, one).data(), &row[b * bb], bb) == 0);
        }
    }
}

TEST_CASE("quantize_row/dequantize_row reject partial blocks") {
    std::vector<float> x(48, 1.0f);
    std::vector<uint8_t> buf(256);
    CHECK_THROWS_WITH_AS(quantize_row(DType::Q5_1, x.data(), buf.data(), 48),
                         "row of 48 elements is not a multiple of the q5_1 block size 32", dd::Error);
    CHECK_THROWS_WITH_AS(dequantize_row(DType::Q4_0, buf.data(), x.data(), 40),
                         "row of 40 elements is not a multiple of the q4_0 block size 32", dd::Error);
}

// ---- byte compatibility with ggml --------------------------------------------------------

TEST_CASE("quantized bytes match ggml's reference quantizers (golden hashes)") {
    const int nblocks = 420;
    const std::vector<float> x = golden_input(nblocks);
    CHECK(fnv1a(x.data(), x.size() * 4) == 0xc41060c5455cb002ULL); // the input itself, so a drift is caught here
    check_golden_hashes(x, {
        {DType::Q4_0, 0xed509708540af9deULL, 0x715c87eef4ad2c37ULL},
        {DType::Q4_1, 0x08a94be0d58b0a42ULL, 0x5f7d68ac0f7bad4dULL},
        {DType::Q5_0, 0x2deed08dc1f9db13ULL, 0x9ce73d4889800253ULL},
        {DType::Q5_1, 0xffac79fae1d9a809ULL, 0x31d8ecd583a44900ULL},
        {DType::Q8_0, 0x3d04e64f2bc4da8cULL, 0xa379f0e886137579ULL},
    });
}
