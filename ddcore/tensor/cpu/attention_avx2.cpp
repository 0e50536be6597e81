// AVX2 attention: the shared flash tile (attention_tile.h) on 8-float vectors.
// A query tile is 2 vectors = 16 rows; 6 x 2 accumulators leave room in the 16 registers.
#include "attention_tile.h"
#include "vexp_avx2.h"

namespace dd::cpu::attn {
namespace {

struct Avx2 {
    using vec = __m256;
    static constexpr int64_t BC = 64;
    static constexpr int W = 8, C = 2, RK = 6, RD = 6;
    static vec zero() { return _mm256_setzero_ps(); }
    static vec load(const float* p) { return _mm256_load_ps(p); }
    static void store(float* p, vec x) { _mm256_store_ps(p, x); }
    static vec bcast(const float* p) { return _mm256_broadcast_ss(p); }
    static vec fma(vec a, vec b, vec c) { return _mm256_fmadd_ps(a, b, c); }
    static vec mul(vec a, vec b) { return _mm256_mul_ps(a, b); }
    static vec add(vec a, vec b) { return _mm256_add_ps(a, b); }
    static vec sub(vec a, vec b) { return _mm256_sub_ps(a, b); }
    static vec max(vec a, vec b) { return _mm256_max_ps(a, b); }
    static vec exp2(vec x) { return vexp::fast_exp2(x); }
    static vec exp2_le0(vec x) { return vexp::fast_exp2_le0(x); }
};

using Flash = FlashTile<Avx2>;

} // namespace

Kernel kernel_avx2() { return Kernel{Flash::BR, true, Flash::scratch_bytes, Flash::run}; }

} // namespace dd::cpu::attn
