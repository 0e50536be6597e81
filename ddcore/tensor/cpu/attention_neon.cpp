// NEON attention: the shared flash tile (attention_tile.h) on 4-float vectors.
// A query tile is 4 vectors = 16 rows; 6 x 4 accumulators fill 24 of the 32 registers.
#include "attention_tile.h"
#include "vexp_neon.h"

namespace dd::cpu::attn {
namespace {

struct Neon {
    using vec = float32x4_t;
    static constexpr int64_t BC = 64;
    static constexpr int W = 4, C = 4, RK = 6, RD = 6;
    static vec zero() { return vdupq_n_f32(0.0f); }
    static vec load(const float* p) { return vld1q_f32(p); }
    static void store(float* p, vec x) { vst1q_f32(p, x); }
    static vec bcast(const float* p) { return vld1q_dup_f32(p); }
    static vec fma(vec a, vec b, vec c) { return vfmaq_f32(c, a, b); }
    static vec mul(vec a, vec b) { return vmulq_f32(a, b); }
    static vec add(vec a, vec b) { return vaddq_f32(a, b); }
    static vec sub(vec a, vec b) { return vsubq_f32(a, b); }
    static vec max(vec a, vec b) { return vmaxq_f32(a, b); }
    static vec exp2(vec x) { return vexp::fast_exp2(x); }
    static vec exp2_le0(vec x) { return vexp::fast_exp2_le0(x); }
};

using Flash = FlashTile<Neon>;

} // namespace

Kernel kernel_neon() { return Kernel{Flash::BR, true, Flash::scratch_bytes, Flash::run}; }

} // namespace dd::cpu::attn
