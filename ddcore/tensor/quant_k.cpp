// K-quant reference conversions, reproducing ggml's quantize_row_q{4,5,6}_K_ref and
// dequantize_row_q{4,5,6}_K (ggml-quants.c) bit for bit: the same searches over candidate
// scales, the same float expressions in the same order, the same rounding trick and the same
// narrowing casts. Any reordering of a sum here changes which candidate wins somewhere, so
// the code keeps ggml's evaluation order even where another order would read better.
#include "fp_strict.h"  // first: ggml's reference rounds a*b+c twice
#include "quant_k.h"

#include <cmath>
#include <cstring>

namespace dd {

namespace {

constexpr float kGroupMaxEps = 1e-15f;  // below this a group is treated as all zero

// Round to nearest by adding 1.5 * 2^23 and reading the mantissa: halves go to even, and for
// |v| > 2^22 (never reached by sane data) the result is whatever the bits say, as in ggml.
int nearest_int(float v) {
    const float biased = v + 12582912.0f;
    int32_t i;
    std::memcpy(&i, &biased, sizeof i);
    return (i & 0x007fffff) - 0x00400000;
}

int clamp_int(int v, int lo, int hi) { return v < lo ? lo : (v > hi ? hi : v); }

// Fits x ≈ scale * L - min_out over n weighted elements with L in [0, nmax] (ggml's
// make_qkx2_quants). Starts from the min/max grid, then tries nstep + 1 stretched grids
// (nmax + rmin + rdelta * is levels across the range) and keeps the one whose weighted least
// squares fit has the smallest weighted squared error. The min is never positive. L is left
// holding the winning levels (the caller keeps them for sub-blocks whose scale quantizes to 0).
float fit_scale_min(int n, int nmax, const float* x, const float* w, uint8_t* L, float* min_out,
                    uint8_t* Laux, float rmin, float rdelta, int nstep) {
    float lo = x[0], hi = x[0];
    float sum_w = w[0];
    float sum_x = sum_w * x[0];
    for (int i = 1; i < n; ++i) {
        if (x[i] < lo) lo = x[i];
        if (x[i] > hi) hi = x[i];
        sum_w += w[i];
        sum_x += w[i] * x[i];
    }
    if (lo > 0) lo = 0;
    if (hi == lo) {
        for (int i = 0; i < n; ++i) L[i] = 0;
        *min_out = -lo;
        return 0.0f;
    }
    float iscale = nmax / (hi - lo);
    float scale = 1 / iscale;
    float best_err = 0;
    for (int i = 0; i < n; ++i) {
        L[i] = static_cast<uint8_t>(clamp_int(nearest_int(iscale * (x[i] - lo)), 0, nmax));
        const float diff = scale * L[i] + lo - x[i];
        best_err += w[i] * (diff * diff);
    }
    // Later grids are laid over the range from the best min so far (lo moves with the winner).
    for (int is = 0; is <= nstep; ++is) {
        iscale = (rmin + rdelta * is + nmax) / (hi - lo);
        float sum_l = 0, sum_l2 = 0, sum_xl = 0;
        for (int i = 0; i < n; ++i) {
            const int l = clamp_int(nearest_int(iscale * (x[i] - lo)), 0, nmax);
            Laux[i] = static_cast<uint8_t>(l);
            sum_l += w[i] * l;
            sum_l2 += w[i] * l * l;
            sum_xl += w[i] * l * x[i];
        }
        const float D = sum_w * sum_l2 - sum_l * sum_l;
        if (!(D > 0)) continue;
        float this_scale = (sum_w * sum_xl - sum_x * sum_l) / D;
        float this_min = (sum_l2 * sum_x - sum_l * sum_xl) / D;
        if (this_min > 0) {
            this_min = 0;
            this_scale = sum_xl / sum_l2;
        }
        float err = 0;
        for (int i = 0; i < n; ++i) {
            const float diff = this_scale * Laux[i] + this_min - x[i];
            err += w[i] * (diff * diff);
        }
        if (err < best_err) {
            for (int i = 0; i < n; ++i) L[i] = Laux[i];
            best_err = err;
            scale = this_scale;
            lo = this_min;
        }
    }
    *min_out = -lo;
    return scale;
}

// Fits x ≈ scale * (L - nmax), L in [0, 2 nmax), weighting each element by x² (ggml's
// make_qx_quants with rmse_type 1 and no importance weights): the grid through the signed max,
// then 18 nearby grids (nmax ± 0.1 k levels), keeping the best least-squares fit.
float fit_scale_symmetric(int n, int nmax, const float* x, int8_t* L) {
    float smax = 0, amax = 0;
    for (int i = 0; i < n; ++i) {
        const float a = std::fabs(x[i]);
        if (a > amax) {
            amax = a;
            smax = x[i];
        }
    }
    if (amax < kGroupMaxEps) {
        for (int i = 0; i < n; ++i) L[i] = 0;
        return 0.0f;
    }
    float iscale = -nmax / smax;
    float sumlx = 0, suml2 = 0;
    for (int i = 0; i < n; ++i) {
        const int l = clamp_int(nearest_int(iscale * x[i]), -nmax, nmax - 1);
        L[i] = static_cast<int8_t>(l + nmax);
        const float w = x[i] * x[i];
        sumlx += w * x[i] * l;
        suml2 += w * l * l;
    }
    float scale = suml2 ? sumlx / suml2 : 0.0f;
    float best = scale * sumlx;
    for (int is = -9; is <= 9; ++is) {
        if (is == 0) continue;
        iscale = -(nmax + 0.1f * is) / smax;
        sumlx = suml2 = 0;
        for (int i = 0; i < n; ++i) {
            const int l = clamp_int(nearest_int(iscale * x[i]), -nmax, nmax - 1);
            const float w = x[i] * x[i];
            sumlx += w * x[i] * l;
            suml2 += w * l * l;
        }
        if (suml2 > 0 && sumlx * sumlx > best * suml2) {
            for (int i = 0; i < n; ++i)
                L[i] = static_cast<int8_t>(nmax + clamp_int(nearest_int(iscale * x[i]), -nmax, nmax - 1));
            scale = sumlx / suml2;
            best = scale * sumlx;
        }
    }
    return scale;
}

// 6-bit sub-block scale and min j of a Q4_K/Q5_K super-block. Sub-blocks 0-3 keep both in the
// low 6 bits of bytes j and j + 4; sub-blocks 4-7 keep their low 4 bits in byte j + 4 (scale low
// nibble, min high nibble) and their top 2 bits in the spare top bits of bytes j - 4 and j.
void unpack_scale_min(int j, const uint8_t* q, uint8_t* sc, uint8_t* m) {
    if (j < 4) {
        *sc = q[j] & 63;
        *m = q[j + 4] & 63;
    } else {
        *sc = (q[j + 4] & 0xF) | ((q[j - 4] >> 6) << 4);
        *m = (q[j + 4] >> 4) | ((q[j] >> 6) << 4);
    }
}

// The inverse of unpack_scale_min for all eight sub-blocks (ls, lm < 64).
void pack_scales_mins(const uint8_t* ls, const uint8_t* lm, uint8_t* q) {
    for (int j = 0; j < 8; ++j) {
        if (j < 4) {
            q[j] = ls[j];
            q[j + 4] = lm[j];
        } else {
            q[j + 4] = static_cast<uint8_t>((ls[j] & 0xF) | ((lm[j] & 0xF) << 4));
            q[j - 4] |= static_cast<uint8_t>((ls[j] >> 4) << 6);
            q[j] |= static_cast<uint8_t>((lm[j] >> 4) << 6);
        }
    }
}

// The shared front half of Q4_K and Q5_K: fit each sub-block of 32 (weights |x| plus the
// sub-block's RMS), quantize the eight scales and mins to 6 bits against fp16 super-scales d and
// dmin, then re-quantize every element against its sub-block's final scale and min.
// L receives the levels in [0, nmax].
void quantize_super_asym(const float* x, int nmax, float rmin, float rdelta, int nstep, uint16_t* d_out,
                         uint16_t* dmin_out, uint8_t* scales_out, uint8_t* L) {
    constexpr int kSub = QK_K / 32;
    float scales[kSub], mins[kSub], w[32];
    uint8_t Laux[32];
    float max_scale = 0, max_min = 0;
    for (int j = 0; j < kSub; ++j) {
        const float* xj = x + 32 * j;
        float sum_x2 = 0;
        for (int l = 0; l < 32; ++l) sum_x2 += xj[l] * xj[l];
        const float rms = std::sqrt(sum_x2 / 32);
        for (int l = 0; l < 32; ++l) w[l] = rms + std::fabs(xj[l]);
        scales[j] = fit_scale_min(32, nmax, xj, w, L + 32 * j, &mins[j], Laux, rmin, rdelta, nstep);
        if (scales[j] > max_scale) max_scale = scales[j];
        if (mins[j] > max_min) max_min = mins[j];
    }
    const float inv_scale = max_scale > 0 ? 63.f / max_scale : 0.f;
    const float inv_min = max_min > 0 ? 63.f / max_min : 0.f;
    uint8_t ls[kSub], lm[kSub];
    for (int j = 0; j < kSub; ++j) {
        // ggml narrows to uint8_t before capping at 63 (a negative level wraps, then caps).
        const uint8_t s = static_cast<uint8_t>(nearest_int(inv_scale * scales[j]));
        const uint8_t m = static_cast<uint8_t>(nearest_int(inv_min * mins[j]));
        ls[j] = s < 63 ? s : 63;
        lm[j] = m < 63 ? m : 63;
    }
    pack_scales_mins(ls, lm, scales_out);
    *d_out = fp32_to_fp16(max_scale / 63.f);
    *dmin_out = fp32_to_fp16(max_min / 63.f);

    const float d_super = fp16_to_fp32(*d_out), dmin_super = fp16_to_fp32(*dmin_out);
    for (int j = 0; j < kSub; ++j) {
        uint8_t sc, m;
        unpack_scale_min(j, scales_out, &sc, &m);
        const float d = d_super * sc;
        if (!d) continue;  // keeps the fit's levels, as ggml does
        const float dm = dmin_super * m;
        for (int l = 0; l < 32; ++l)
            L[32 * j + l] = static_cast<uint8_t>(clamp_int(nearest_int((x[32 * j + l] + dm) / d), 0, nmax));
    }
}

} // namespace

void quantize_row_q4_k(const float* x, BlockQ4_K* y, int64_t n) {
    uint8_t L[QK_K];
    for (int64_t b = 0; b < n / QK_K; ++b, x += QK_K) {
        BlockQ4_K& out = y[b];
        quantize_super_asym(x, 15, -1.f, 0.1f, 20, &out.d, &out.dmin, out.scales, L);
        for (int g = 0; g < QK_K / 64; ++g)
            for (int l = 0; l < 32; ++l)
                out.qs[32 * g + l] = static_cast<uint8_t>(L[64 * g + l] | (L[64 * g + 32 + l] << 4));
    }
}

void quantize_row_q5_k(const float* x, BlockQ5_K* y, int64_t n) {
    uint8_t L[QK_K];
    for (int64_t b = 0; b < n / QK_K; ++b, x += QK_K) {
        BlockQ5_K& out = y[b];
        quantize_super_asym(x, 31, -0.5f, 0.1f, 15, &out.d, &out.dmin, out.scales, L);
        std::memset(out.qh, 0, sizeof out.qh);
        for (int g = 0; g < QK_K / 64; ++g) {
            for (int l = 0; l < 32; ++l) {
                const int lo = L[64 * g + l], hi = L[64 * g + 32 + l];
                out.qh[l] |= static_cast<uint8_t>(((lo >> 4) << (2 * g)) | ((hi >> 4) << (2 * g + 1)));
                out.qs[32 * g + l] = static_cast<uint8_t>((lo & 0xF) | ((hi & 0xF) << 4));
            }
        }
    }
}

void quantize_row_q6_k(const float* x, BlockQ6_K* y, int64_t n) {
    constexpr int kSub = QK_K / 16;
    int8_t L[QK_K];
    float scales[kSub];
    for (int64_t b = 0; b < n / QK_K; ++b, x += QK_K) {
        BlockQ6_K& out = y[b];
        float max_scale = 0, max_abs = 0;
        for (int j = 0; j < kSub; ++j) {
            scales[j] = fit_scale_symmetric(16, 32, x + 16 * j, L + 16 * j);
            if (std::fabs(scales[j]) > max_abs) {
                max_abs = std::fabs(scales[j]);
                max_scale = scales[j];
            }
        }
        if (max_abs < kGroupMaxEps) {
            std::memset(&out, 0, sizeof out);
            continue;
        }
        // The signed largest scale maps to -128, so the 8-bit scales use their full range.
        const float iscale = -128.f / max_scale;
        out.d = fp32_to_fp16(1 / iscale);
        for (int j = 0; j < kSub; ++j) {
            const int s = nearest_int(iscale * scales[j]);
            out.scales[j] = static_cast<int8_t>(s < 127 ? s : 127);
        }
        const float d_super = fp16_to_fp32(out.d);
        for (int j = 0; j < kSub; ++j) {
            const float d = d_super * out.scales[j];
            if (!d) continue;
            for (int l = 0; l < 16; ++l)
                L[16 * j + l] = static_cast<int8_t>(clamp_int(nearest_int(x[16 * j + l] / d), -32, 31) + 32);
        }
        // Each half of 128 elements: ql byte l holds elements l (low) and l + 64 (high), byte
        // l + 32 elements l + 32 and l + 96; qh byte l their top two bits, in that order.
        for (int h = 0; h < 2; ++h) {
            const int8_t* Lh = L + 128 * h;
            uint8_t* ql = out.ql + 64 * h;
            uint8_t* qh = out.qh + 32 * h;
            for (int l = 0; l < 32; ++l) {
                const int q1 = Lh[l], q2 = Lh[l + 32], q3 = Lh[l + 64], q4 = Lh[l + 96];
                ql[l] = static_cast<uint8_t>((q1 & 0xF) | ((q3 & 0xF) << 4));
                ql[l + 32] = static_cast<uint8_t>((q2 & 0xF) | ((q4 & 0xF) << 4));
                qh[l] = static_cast<uint8_t>((q1 >> 4) | ((q2 >> 4) << 2) | ((q3 >> 4) << 4) | ((q4 >> 4) << 6));
            }
        }
    }
}

void dequantize_row_q4_k(const BlockQ4_K* x, float* y, int64_t n) {
    for (int64_t b = 0; b < n / QK_K; ++b) {
        const float d = fp16_to_fp32(x[b].d), dmin = fp16_to_fp32(x[b].dmin);
        const uint8_t* q = x[b].qs;
        for (int g = 0; g < QK_K / 64; ++g, q += 32) {
            uint8_t sc, m;
            unpack_scale_min(2 * g, x[b].scales, &sc, &m);
            const float d1 = d * sc, m1 = dmin * m;
            unpack_scale_min(2 * g + 1, x[b].scales, &sc, &m);
            const float d2 = d * sc, m2 = dmin * m;
            for (int l = 0; l < 32; ++l) *y++ = d1 * (q[l] & 0xF) - m1;
            for (int l = 0; l < 32; ++l) *y++ = d2 * (q[l] >> 4) - m2;
        }
    }
}

void dequantize_row_q5_k(const BlockQ5_K* x, float* y, int64_t n) {
    for (int64_t b = 0; b < n / QK_K; ++b) {
        const float d = fp16_to_fp32(x[b].d), dmin = fp16_to_fp32(x[b].dmin);
        const uint8_t* ql = x[b].qs;
        const uint8_t* qh = x[b].qh;
        for (int g = 0; g < QK_K / 64; ++g, ql += 32) {
            uint8_t sc, m;
            unpack_scale_min(2 * g, x[b].scales, &sc, &m);
            const float d1 = d * sc, m1 = dmin * m;
            unpack_scale_min(2 * g + 1, x[b].scales, &sc, &m);
            const float d2 = d * sc, m2 = dmin * m;
            const uint8_t u1 = uint8_t(1u << (2 * g)), u2 = uint8_t(2u << (2 * g));
            for (int l = 0; l < 32; ++l) *y++ = d1 * ((ql[l] & 0xF) + (qh[l] & u1 ? 16 : 0)) - m1;
            for (int l = 0; l < 32; ++l) *y++ = d2 * ((ql[l] >> 4) + (qh[l] & u2 ? 16 : 0)) - m2;
        }
    }
}

void dequantize_row_q6_k(const BlockQ6_K* x, float* y, int64_t n) {
    for (int64_t b = 0; b < n / QK_K; ++b) {
        const float d = fp16_to_fp32(x[b].d);
        for (int h = 0; h < 2; ++h, y += 128) {
            const uint8_t* ql = x[b].ql + 64 * h;
            const uint8_t* qh = x[b].qh + 32 * h;
            const int8_t* sc = x[b].scales + 8 * h;
            for (int l = 0; l < 32; ++l) {
                const int is = l / 16;
                const int q1 = ((ql[l] & 0xF) | (((qh[l] >> 0) & 3) << 4)) - 32;
                const int q2 = ((ql[l + 32] & 0xF) | (((qh[l] >> 2) & 3) << 4)) - 32;
                const int q3 = ((ql[l] >> 4) | (((qh[l] >> 4) & 3) << 4)) - 32;
                const int q4 = ((ql[l + 32] >> 4) | (((qh[l] >> 6) & 3) << 4)) - 32;
                y[l] = d * sc[is] * q1;
                y[l + 32] = d * sc[is + 2] * q2;
                y[l + 64] = d * sc[is + 4] * q3;
                y[l + 96] = d * sc[is + 6] * q4;
            }
        }
    }
}

} // namespace dd
