// The K-quants (Q4_K, Q5_K, Q6_K): layouts pinned by hand-made super-blocks, the quantizer's
// grid search, round-trip error, and byte compatibility with ggml's reference quantizers
// (golden hashes, as the last test says).
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "quant_test_util.h"
#include "tensor/dtype.h"
#include "tensor/error.h"
#include "tensor/quant.h"
#include "test_util.h"

using namespace dd;
using namespace ddtest;

namespace {

const DType kKTypes[] = {DType::Q4_K, DType::Q5_K, DType::Q6_K};

// Super-blocks that exercise the K-quant searches: the 32-element golden blocks (sub-blocks of
// wildly different scales inside one super-block, ties, zeros, outliers, fp16-subnormal scales)
// followed by whole-super-block cases: weight-like noise, all zero, positive and negative
// constants, all positive, one outlier, values below the all-zero threshold, and half-empty.
std::vector<float> kquant_input() {
    std::vector<float> x = golden_input(64 * 8);
    Lcg r{777};
    auto super = [&](auto f) {
        for (int j = 0; j < QK_K; ++j) x.push_back(f(j));
    };
    for (int b = 0; b < 16; ++b) {
        const float s = std::ldexp(1.0f, -(b % 8)) * 0.05f;
        super([&](int) { return r.uniform() * s; });
    }
    super([](int) { return 0.0f; });
    super([](int) { return 0.75f; });
    super([](int) { return -0.3f; });
    super([&](int) { return r.uniform() + 2.0f; });
    super([&](int j) { return j == 77 ? 1000.0f : r.uniform(); });
    super([&](int) { return r.uniform() * 1e-20f; });
    super([&](int j) { return j < 128 ? 0.0f : r.uniform() * 4; });
    super([&](int j) { return float(r.below(31) - 15) * 0.5f + (j % 2 ? 0.25f : 0.0f); });
    return x;  // 88 super-blocks
}

// The 6-bit scale/min of sub-block j of a Q4_K/Q5_K block, decoded the way ggml does.
void scale_min(const uint8_t* q, int j, int* sc, int* m) {
    if (j < 4) {
        *sc = q[j] & 63;
        *m = q[j + 4] & 63;
    } else {
        *sc = (q[j + 4] & 0xF) | ((q[j - 4] >> 6) << 4);
        *m = (q[j + 4] >> 4) | ((q[j] >> 6) << 4);
    }
}

// Sub-block scales (k) and mins (m) of the hand-made Q4_K / Q5_K blocks, and their packing:
//   bytes 0-3:  k0..k3 | (top 2 bits of k4..k7) << 6   -> 63|0, 1|3<<6, 17|3<<6, 32|2<<6
//   bytes 4-7:  m0..m3 | (top 2 bits of m4..m7) << 6   -> 0|2<<6, 63|0, 7|3<<6, 20|1<<6
//   bytes 8-11: (k4..k7 & 15) | (m4..m7 & 15) << 4     -> 5|8<<4, 0|2<<4, 12|15<<4, 1|1<<4
const int kSubScale[8] = {63, 1, 17, 32, 5, 48, 60, 33};
const int kSubMin[8] = {0, 63, 7, 20, 40, 2, 63, 17};
const uint8_t kPackedScales[12] = {0x3f, 0xc1, 0xd1, 0xa0, 0x80, 0x3f, 0xc7, 0x54, 0x85, 0x20, 0xfc, 0x11};

// x = D * k_j * q - Dmin * m_j with D = 1/16, Dmin = 1/8 and q visiting 0 and nmax in every
// sub-block: exactly representable, so the quantizer must find these very integers.
std::vector<float> on_asym_grid(int nmax, int stride, std::vector<int>* q) {
    std::vector<float> x(QK_K);
    q->resize(QK_K);
    for (int e = 0; e < QK_K; ++e) {
        const int j = e / 32, l = e % 32;
        (*q)[size_t(e)] = (l * stride + j) % (nmax + 1);
        x[size_t(e)] = 0.0625f * float(kSubScale[j] * (*q)[size_t(e)]) - 0.125f * float(kSubMin[j]);
    }
    return x;
}

} // namespace

TEST_CASE("q4_k layout: a block built on its own grid, checked byte by byte") {
    std::vector<int> q;
    const std::vector<float> x = on_asym_grid(15, 7, &q);
    BlockQ4_K b;
    quantize_row(DType::Q4_K, x.data(), &b, QK_K);
    CHECK(b.d == 0x2c00);    // 63 * D / 63 = 1/16
    CHECK(b.dmin == 0x3000); // 1/8
    CHECK(std::memcmp(b.scales, kPackedScales, 12) == 0);
    for (int j = 0; j < 8; ++j) {
        int sc, m;
        scale_min(b.scales, j, &sc, &m);
        CHECK(sc == kSubScale[j]);
        CHECK(m == kSubMin[j]);
    }
    // Byte 32g + l: element 64g + l in the low nibble, 64g + 32 + l in the high one.
    for (int g = 0; g < 4; ++g)
        for (int l = 0; l < 32; ++l) CHECK(b.qs[32 * g + l] == uint8_t(q[64 * g + l] | q[64 * g + 32 + l] << 4));
    CHECK(b.qs[0] == 0x10); // element 0: q = 0, element 32 (sub-block 1): q = 1
    CHECK(round_trip(DType::Q4_K, x) == x);
}

TEST_CASE("q5_k layout: the fifth bits go to qh, two bits per 64-element group") {
    std::vector<int> q;
    const std::vector<float> x = on_asym_grid(31, 13, &q);
    BlockQ5_K b;
    quantize_row(DType::Q5_K, x.data(), &b, QK_K);
    CHECK(b.d == 0x2c00);
    CHECK(b.dmin == 0x3000);
    CHECK(std::memcmp(b.scales, kPackedScales, 12) == 0);
    for (int g = 0; g < 4; ++g) {
        for (int l = 0; l < 32; ++l) {
            const int lo = q[64 * g + l], hi = q[64 * g + 32 + l];
            CHECK(b.qs[32 * g + l] == uint8_t((lo & 15) | (hi & 15) << 4));
            CHECK(((b.qh[l] >> (2 * g)) & 1) == lo >> 4);
            CHECK(((b.qh[l] >> (2 * g + 1)) & 1) == hi >> 4);
        }
    }
    // Column 1: q = 13, 14, 15 in sub-blocks 0-2, then 16..20: bits 3-7 set.
    CHECK(b.qh[0] == 0x00);
    CHECK(b.qh[1] == 0xf8);
    CHECK(round_trip(DType::Q5_K, x) == x);
}

TEST_CASE("q6_k layout: signed 8-bit sub-scales, 4 + 2 bit quants split across ql and qh") {
    // x = (c_j / 1024) (q - 32) with q = 0 in every sub-block, so each sub-block's signed max is
    // -32 c_j / 1024; the largest scale maps to -128, so d = -1/1024 and the scales are -c_j.
    const int c[16] = {128, 1, 2, 3, 64, 100, 127, 5, 17, 33, 90, 126, 7, 8, 45, 77};
    std::vector<int> q(QK_K);
    std::vector<float> x(QK_K);
    for (int e = 0; e < QK_K; ++e) {
        const int j = e / 16, l = e % 16;
        q[size_t(e)] = l == 0 ? 0 : (l * 17 + 3 * j) % 64;
        x[size_t(e)] = float(c[j] * (q[size_t(e)] - 32)) / 1024.0f;
    }
    BlockQ6_K b;
    quantize_row(DType::Q6_K, x.data(), &b, QK_K);
    CHECK(b.d == 0x9400); // -2^-10
    for (int j = 0; j < 16; ++j) CHECK(b.scales[j] == -c[j]);
    for (int h = 0; h < 2; ++h) {
        const int* Q = &q[size_t(128 * h)];
        for (int l = 0; l < 32; ++l) {
            CHECK(b.ql[64 * h + l] == uint8_t((Q[l] & 15) | (Q[l + 64] & 15) << 4));
            CHECK(b.ql[64 * h + l + 32] == uint8_t((Q[l + 32] & 15) | (Q[l + 96] & 15) << 4));
            CHECK(b.qh[32 * h + l] ==
                  uint8_t((Q[l] >> 4) | (Q[l + 32] >> 4) << 2 | (Q[l + 64] >> 4) << 4 | (Q[l + 96] >> 4) << 6));
        }
    }
    // Element 1 (q = 17) and element 65 (sub-block 4, l = 1: q = 29): ql[1] = 1 | 13 << 4;
    // their top bits 1 and 1, with element 33 (sub-block 2, l = 1: q = 23 -> 1) and element 97
    // (sub-block 6, l = 1: q = 35 -> 2): qh[1] = 1 | 1 << 2 | 1 << 4 | 2 << 6.
    CHECK(b.ql[1] == 0xd1);
    CHECK(b.qh[1] == 0x95);
    CHECK(round_trip(DType::Q6_K, x) == x);
}

TEST_CASE("k-quants: hand-written blocks dequantize as ggml defines them") {
    BlockQ4_K a{};
    a.d = fp32_to_fp16(0.5f);
    a.dmin = fp32_to_fp16(0.25f);
    std::memcpy(a.scales, kPackedScales, 12);
    a.qs[0] = 0x3c;   // element 0: q = 12 (sub-block 0); element 32: q = 3 (sub-block 1)
    a.qs[100] = 0xf1; // group 3, l = 4: element 196 (sub-block 6) q = 1; element 228 (7) q = 15
    float y[QK_K];
    dequantize_row(DType::Q4_K, &a, y, QK_K);
    CHECK(y[0] == 0.5f * 63 * 12 - 0.25f * 0);
    CHECK(y[32] == 0.5f * 1 * 3 - 0.25f * 63);
    CHECK(y[196] == 0.5f * 60 * 1 - 0.25f * 63);
    CHECK(y[228] == 0.5f * 33 * 15 - 0.25f * 17);
    CHECK(y[1] == 0.0f);       // q = 0, m = 0
    CHECK(y[160] == -0.5f);    // sub-block 5: q = 0, m = 2

    BlockQ5_K b5{};
    b5.d = fp32_to_fp16(1.0f);
    b5.dmin = fp32_to_fp16(1.0f);
    std::memcpy(b5.scales, kPackedScales, 12);
    b5.qs[33] = 0x21; // group 1, l = 1: element 65 q low 1, element 97 q low 2
    b5.qh[1] = 0x08;  // bit 3 = group 1, high element: element 97 gets +16
    dequantize_row(DType::Q5_K, &b5, y, QK_K);
    CHECK(y[65] == 17.0f * 1 - 7);        // sub-block 2: k 17, m 7
    CHECK(y[97] == 32.0f * 18 - 20);      // sub-block 3: k 32, m 20

    BlockQ6_K b6{};
    b6.d = fp32_to_fp16(0.5f);
    for (int j = 0; j < 16; ++j) b6.scales[j] = int8_t(j - 8);
    b6.ql[5] = 0x0f;   // element 5: low 15; element 69: low 0
    b6.qh[5] = 0x03 | 0x02 << 4;  // element 5: high 3 -> q 63; element 69: high 2 -> q 32
    b6.ql[64 + 40] = 0x70; // half 1, byte 40 = l 8 + 32: element 128 + 40 low 0, element 128 + 104 low 7
    dequantize_row(DType::Q6_K, &b6, y, QK_K);
    CHECK(y[5] == 0.5f * -8 * 31);    // sub-block 0: scale -8, q - 32 = 31
    CHECK(y[69] == 0.0f);             // q - 32 = 0
    CHECK(y[168] == 0.5f * 2 * -32);  // sub-block 10: scale 2, q = 0
    CHECK(y[232] == 0.5f * 6 * -25);  // sub-block 14: scale 6, q = 7
}

TEST_CASE("k-quants: all-zero super-blocks are all-zero bytes and decode to zeros") {
    const std::vector<float> x(2 * QK_K, 0.0f);
    for (DType t : kKTypes) {
        CAPTURE(std::string(dtype_name(t)));
        const std::vector<uint8_t> q = quantize(t, x);
        CHECK(q == std::vector<uint8_t>(q.size(), 0));
        for (float v : dequantize(t, q, x.size())) CHECK(v == 0.0f);
    }
}

TEST_CASE("k-quants: every element sits on the nearest level of its sub-block's grid") {
    // The searches choose the grids; the final pass must then round each element to the
    // nearest level of the stored (fp16 / 6- or 8-bit) scale and min, clamped to the level range.
    const std::vector<float> x = kquant_input();
    for (DType t : kKTypes) {
        CAPTURE(std::string(dtype_name(t)));
        const std::vector<uint8_t> q = quantize(t, x);
        const std::vector<float> y = dequantize(t, q, x.size());
        const size_t bb = dtype_traits(t).block_bytes;
        for (size_t b = 0; b < x.size() / QK_K; ++b) {
            const uint8_t* blk = &q[b * bb];
            for (int e = 0; e < QK_K; ++e) {
                double step, lo, levels;  // grid: lo + step * i, i = 0 .. levels - 1
                if (t == DType::Q6_K) {
                    const auto* k6 = reinterpret_cast<const BlockQ6_K*>(blk);
                    step = double(fp16_to_fp32(k6->d)) * k6->scales[e / 16];
                    lo = -32 * step;
                    levels = 64;
                } else {
                    const uint16_t* h = reinterpret_cast<const uint16_t*>(blk);
                    int sc, m;
                    scale_min(blk + 4, e / 32, &sc, &m);
                    step = double(fp16_to_fp32(h[0])) * sc;
                    lo = -double(fp16_to_fp32(h[1])) * m;
                    levels = t == DType::Q4_K ? 16 : 32;
                }
                if (step == 0) continue;  // a zero scale keeps the fit's levels; all decode to lo
                const double v = x[b * QK_K + size_t(e)];
                double best = INFINITY;
                for (int i = 0; i < int(levels); ++i) best = std::fmin(best, std::fabs(v - (lo + step * i)));
                const double err = std::fabs(v - y[b * QK_K + size_t(e)]);
                REQUIRE(err <= best + std::fabs(step) * 1e-5 + 1e-30);
            }
        }
    }
}

TEST_CASE("k-quants: round-trip error on weight-like data stays within the measured envelope") {
    // RMS error over the RMS spread of each super-block, on uniform data of 9 scales, a quarter
    // of it offset by one half-range. An ideal b-bit grid over the range gives 1 / (2^b - 1)
    // (0.067, 0.032, 0.016 for b = 4, 5, 6); the fitted grids clip a little and win a little,
    // and the symmetric q6_k spends half its levels on an offset block (its worst case).
    // Bounds: the values these (ggml-identical) quantizers measure here, plus ~10%.
    Lcg r{31337};
    const int nsuper = 64;
    std::vector<float> x(size_t(nsuper) * QK_K);
    for (int b = 0; b < nsuper; ++b) {
        const float s = std::ldexp(1.0f, b % 9 - 6);
        for (int j = 0; j < QK_K; ++j) x[size_t(b) * QK_K + size_t(j)] = r.uniform() * s + (b % 4 == 1 ? s : 0.0f);
    }
    struct Envelope { DType t; double worst, mean; };
    for (const Envelope& env : {Envelope{DType::Q4_K, 0.069, 0.061}, Envelope{DType::Q5_K, 0.034, 0.031},
                                Envelope{DType::Q6_K, 0.032, 0.0185}}) {
        CAPTURE(std::string(dtype_name(env.t)));
        const std::vector<float> y = round_trip(env.t, x);
        double worst = 0, sum = 0;
        for (int b = 0; b < nsuper; ++b) {
            double e2 = 0, x2 = 0, mean = 0;
            for (int j = 0; j < QK_K; ++j) mean += x[size_t(b) * QK_K + size_t(j)];
            mean /= QK_K;
            for (int j = 0; j < QK_K; ++j) {
                const size_t i = size_t(b) * QK_K + size_t(j);
                e2 += (double(x[i]) - y[i]) * (double(x[i]) - y[i]);
                x2 += (x[i] - mean) * (x[i] - mean);  // spread about the mean: offsets cost nothing
            }
            const double rel = std::sqrt(e2 / x2);
            worst = std::fmax(worst, rel);
            sum += rel;
        }
        INFO(std::string(dtype_name(env.t)) << ": worst " << worst << ", mean " << sum / nsuper);
        CHECK(worst < env.worst);
        CHECK(sum / nsuper < env.mean);
    }
}

TEST_CASE("k-quants: a row quantizes super-block by super-block; partial blocks are refused") {
    Lcg r{5};
    std::vector<float> x(3 * QK_K);
    for (float& v : x) v = r.uniform();
    for (DType t : kKTypes) {
        CAPTURE(std::string(dtype_name(t)));
        const std::vector<uint8_t> row = quantize(t, x);
        const size_t bb = dtype_traits(t).block_bytes;
        for (int b = 0; b < 3; ++b) {
            const std::vector<float> one(x.begin() + b * QK_K, x.begin() + (b + 1) * QK_K);
            CHECK(std::memcmp(quantize(t, one).data(), &row[size_t(b) * bb], bb) == 0);
        }
        std::vector<uint8_t> buf(1024);
        CHECK_THROWS_AS(quantize_row(t, x.data(), buf.data(), 288), dd::Error);
        CHECK_THROWS_AS(dequantize_row(t, buf.data(), x.data(), 32), dd::Error);
    }
}

TEST_CASE("k-quant bytes match ggml's quantize_row_q*_K_ref (golden hashes)") {
    // The python gguf package has no K-quant quantizers (only dequantizers), so these hashes
    // come from ggml's own reference: quantize_row_q{4,5,6}_K_ref and dequantize_row_q{4,5,6}_K
    // of ggml-org/ggml src/ggml-quants.c (commit d99724f2), built as plain C with -O2
    // -ffp-contract=off (as ggml-base is: no FMA), run on kquant_input(). The dequantized hashes
    // were confirmed again by gguf-py 0.19.0's numpy dequantizers on ggml's bytes.
    const std::vector<float> x = kquant_input();
    REQUIRE(x.size() == 88 * size_t(QK_K));
    CHECK(fnv1a(x.data(), x.size() * 4) == 0x88053b1eab63e4b6ULL);
    check_golden_hashes(x, {
        {DType::Q4_K, 0x92c55cb2812c9543ULL, 0xbe6d5d886f81eedbULL},
        {DType::Q5_K, 0xe8f0d67d811122e3ULL, 0x6da61c33db34e83fULL},
        {DType::Q6_K, 0xe0bc37f78597c423ULL, 0x43bf5003b28f23a8ULL},
    });
}
