// AVX-512 attention: the shared flash tile (attention_tile.h) on 16-float vectors.
// A query tile is 4 vectors = 64 rows; 6 x 4 accumulators fill 24 of the 32 registers.
#include "attention_tile.h"
#include "vexp_avx512.h"

namespace dd::cpu::attn {
namespace {

struct Avx512 {
    using vec = __m512;
    static constexpr int64_t BC = 64;
    static constexpr int W = 16, C = 4, RK = 6, RD = 6;
    static vec zero() { return _mm512_setzero_ps(); }
    static vec load(const float* p) { return _mm512_load_ps(p); }
    static void store(float* p, vec x) { _mm512_store_ps(p, x); }
    static vec bcast(const float* p) { return _mm512_set1_ps(*p); }
    static vec fma(vec a, vec b, vec c) { return _mm512_fmadd_ps(a, b, c); }
    static vec mul(vec a, vec b) { return _mm512_mul_ps(a, b); }
    static vec add(vec a, vec b) { return _mm512_add_ps(a, b); }
    static vec sub(vec a, vec b) { return _mm512_sub_ps(a, b); }
    static vec max(vec a, vec b) { return _mm512_max_ps(a, b); }
    static vec exp2(vec x) { return vexp::fast_exp2(x); }
    static vec exp2_le0(vec x) { return vexp::fast_exp2_le0(x); }
};

using Flash = FlashTile<Avx512>;

} // namespace

Kernel kernel_avx512() { return Kernel{Flash::BR, true, Flash::scratch_bytes, Flash::run}; }

} // namespace dd::cpu::attn
