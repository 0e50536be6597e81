// Operands of the int8 GEMM (qgemm.h): activation rows quantized to 8-bit blocks, and every
// weight block type rewritten as sub-blocks of small integer codes with an f32 scale and offset,
// interleaved by column groups for the micro-kernels. Both run once per matmul call: O(M*K)
// and O(N*K) against the product's O(M*N*K).
#include <algorithm>
#include <cmath>
#include <cstring>

#include "../quant.h"
#include "qgemm.h"

namespace dd::cpu::qgemm {

bool has_format(DType t, Format* f) {
    switch (t) {
    case DType::Q8_0: *f = {32, true}; return true;
    case DType::Q4_0: case DType::Q4_1: case DType::Q5_0: case DType::Q5_1:
    case DType::Q4_K: case DType::Q5_K: *f = {32, false}; return true;
    case DType::Q6_K: *f = {16, false}; return true;
    default: return false;
    }
}

void quantize_row_q8(const float* x, int64_t K, int sub, int8_t* q, float* s, int32_t* isum) {
    for (int64_t b = 0; b < K; b += 32, x += 32, q += 32) {
        float amax = 0;
        for (int k = 0; k < 32; ++k) amax = std::max(amax, std::fabs(x[k]));
        const float d = amax / 127.0f, id = d > 0 ? 1.0f / d : 0.0f;
        for (int k = 0; k < 32; ++k) {
            const float r = std::round(x[k] * id);  // |r| <= 127 up to rounding of id
            q[k] = static_cast<int8_t>(std::isfinite(r) ? std::clamp(r, -127.0f, 127.0f) : 0.0f);
        }
        for (int h = 0; h < 32; h += sub, s += 2) {
            int sum = 0;
            for (int k = h; k < h + sub; ++k) sum += q[k];
            s[0] = d;
            s[1] = d * float(sum);
            if (isum) *isum++ = sum;
        }
    }
}

namespace {

// One weight row decoded: codes q[K], and dw, cw per sub-block.
struct Decoded {
    int8_t* q;
    float* dw;
    float* cw;
};

uint8_t k_scale(const uint8_t* sc, int j, bool min) {
    // ggml's get_scale_min_k4: 6-bit scale and min of sub-block j.
    if (j < 4) return min ? sc[j + 4] & 63 : sc[j] & 63;
    return min ? uint8_t((sc[j + 4] >> 4) | ((sc[j] >> 6) << 4))
               : uint8_t((sc[j + 4] & 0xF) | ((sc[j - 4] >> 6) << 4));
}

// The 32-blocks: nibbles (element l in the low half of byte l, l + 16 in the high half), an
// optional fifth bit from qh, and the offset folded into cw.
template <class Block>
void decode_32(const Block* b, int64_t nb, int bits, Decoded o) {
    for (int64_t i = 0; i < nb; ++i, o.q += 32) {
        uint32_t qh = 0;
        if constexpr (sizeof(Block) == sizeof(BlockQ5_0) || sizeof(Block) == sizeof(BlockQ5_1))
            std::memcpy(&qh, b[i].qh, 4);
        for (int l = 0; l < 16; ++l) {
            int lo = b[i].qs[l] & 0xF, hi = b[i].qs[l] >> 4;
            if (bits == 5) {
                lo |= int((qh >> l) & 1) << 4;
                hi |= int((qh >> (l + 16)) & 1) << 4;
            }
            o.q[l] = int8_t(lo);
            o.q[l + 16] = int8_t(hi);
        }
        const float d = fp16_to_fp32(b[i].d);
        o.dw[i] = d;
        if constexpr (sizeof(Block) == sizeof(BlockQ4_1) || sizeof(Block) == sizeof(BlockQ5_1)) {
            o.cw[i] = fp16_to_fp32(b[i].m);
        } else {
            o.cw[i] = -float(1 << (bits - 1)) * d;  // exact: a power of two times d
        }
    }
}

void decode_q8_0(const BlockQ8_0* b, int64_t nb, Decoded o) {
    for (int64_t i = 0; i < nb; ++i) {
        std::memcpy(o.q + 32 * i, b[i].qs, 32);
        o.dw[i] = fp16_to_fp32(b[i].d);
        o.cw[i] = 0;
    }
}

// Q4_K / Q5_K: 8 sub-blocks of 32 per super-block; dw and cw are the products the scalar
// dequantizer forms (d * sc, dmin * m), so the rewrite is the same function of the bits.
template <class Block, bool Five>
void decode_k(const Block* b, int64_t nb, Decoded o) {
    for (int64_t i = 0; i < nb; ++i) {
        const float d = fp16_to_fp32(b[i].d), dmin = fp16_to_fp32(b[i].dmin);
        for (int g = 0; g < 4; ++g) {
            const uint8_t* qs = b[i].qs + 32 * g;
            for (int h = 0; h < 2; ++h) {
                const int j = 2 * g + h;
                int8_t* q = o.q + 256 * i + 32 * j;
                for (int l = 0; l < 32; ++l) {
                    int v = h ? qs[l] >> 4 : qs[l] & 0xF;
                    if constexpr (Five) v |= ((b[i].qh[l] >> j) & 1) << 4;
                    q[l] = int8_t(v);
                }
                o.dw[8 * i + j] = d * float(k_scale(b[i].scales, j, false));
                o.cw[8 * i + j] = -(dmin * float(k_scale(b[i].scales, j, true)));
            }
        }
    }
}

// Q6_K: 16 sub-blocks of 16, codes 0..63 standing for q - 32.
void decode_q6_k(const BlockQ6_K* b, int64_t nb, Decoded o) {
    for (int64_t i = 0; i < nb; ++i) {
        const float d = fp16_to_fp32(b[i].d);
        int8_t* q = o.q + 256 * i;
        for (int h = 0; h < 2; ++h, q += 128) {
            const uint8_t* ql = b[i].ql + 64 * h;
            const uint8_t* qh = b[i].qh + 32 * h;
            for (int l = 0; l < 32; ++l) {
                q[l] = int8_t((ql[l] & 0xF) | ((qh[l] & 3) << 4));
                q[l + 32] = int8_t((ql[l + 32] & 0xF) | (((qh[l] >> 2) & 3) << 4));
                q[l + 64] = int8_t((ql[l] >> 4) | (((qh[l] >> 4) & 3) << 4));
                q[l + 96] = int8_t((ql[l + 32] >> 4) | (((qh[l] >> 6) & 3) << 4));
            }
        }
        for (int j = 0; j < 16; ++j) {
            const float dw = d * float(b[i].scales[j]);
            o.dw[16 * i + j] = dw;
            o.cw[16 * i + j] = -32.0f * dw;
        }
    }
}

void decode_row(DType t, const void* src, int64_t K, Decoded o) {
    switch (t) {
    case DType::Q8_0: return decode_q8_0(static_cast<const BlockQ8_0*>(src), K / 32, o);
    case DType::Q4_0: return decode_32(static_cast<const BlockQ4_0*>(src), K / 32, 4, o);
    case DType::Q4_1: return decode_32(static_cast<const BlockQ4_1*>(src), K / 32, 4, o);
    case DType::Q5_0: return decode_32(static_cast<const BlockQ5_0*>(src), K / 32, 5, o);
    case DType::Q5_1: return decode_32(static_cast<const BlockQ5_1*>(src), K / 32, 5, o);
    case DType::Q4_K: return decode_k<BlockQ4_K, false>(static_cast<const BlockQ4_K*>(src), K / 256, o);
    case DType::Q5_K: return decode_k<BlockQ5_K, true>(static_cast<const BlockQ5_K*>(src), K / 256, o);
    case DType::Q6_K: return decode_q6_k(static_cast<const BlockQ6_K*>(src), K / 256, o);
    default: return;  // callers check has_format first
    }
}

} // namespace

void pack_weights(DType t, const void* w, size_t row_bytes, int64_t N, int64_t K, int width,
                  int64_t g0, int64_t g1, uint8_t* dst, float* scratch) {
    Format f{};
    has_format(t, &f);
    const int64_t nsub = K / f.sub, sb = sub_bytes(f.sub, width), gb = nsub * sb;
    // Decoded rows of one group, reused group to group.
    float* const scales = scratch;
    int8_t* const codes = reinterpret_cast<int8_t*>(scratch + 2 * size_t(width) * size_t(nsub));
    const auto* base = static_cast<const unsigned char*>(w);
    for (int64_t g = g0; g < g1; ++g) {
        uint8_t* out = dst + (g - g0) * gb;
        for (int c = 0; c < width; ++c) {
            const int64_t n = g * width + c;
            Decoded o{codes + c * K, scales + 2 * c * nsub, scales + (2 * c + 1) * nsub};
            if (n < N) {
                decode_row(t, base + size_t(n) * row_bytes, K, o);
            } else {
                std::memset(o.q, 0, size_t(K));
                std::fill(o.dw, o.dw + 2 * nsub, 0.0f);  // dw and cw are adjacent
            }
        }
        for (int64_t s = 0; s < nsub; ++s, out += sb) {
            for (int step = 0; step < f.sub / 4; ++step)
                for (int c = 0; c < width; ++c)
                    std::memcpy(out + (step * width + c) * 4, codes + c * K + s * f.sub + 4 * step, 4);
            auto* dw = reinterpret_cast<float*>(out + int64_t(f.sub) * width);
            for (int c = 0; c < width; ++c) {
                dw[c] = scales[size_t(2 * c * nsub + s)];
                dw[width + c] = scales[size_t((2 * c + 1) * nsub + s)];
            }
        }
    }
}

} // namespace dd::cpu::qgemm
