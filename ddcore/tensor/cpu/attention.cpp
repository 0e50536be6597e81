// Attention driver: checks arguments, resolves the kv group table into per-(batch, head) row
// pointers, and spreads (batch, head, query tile) work items over OpenMP threads. The maths
// lives in the per-ISA tile kernels (attention_<isa>.cpp).
#include <omp.h>

#include <algorithm>
#include <cstring>
#include <vector>

#include "../error.h"
#include "attention_impl.h"
#include "kernels.h"

namespace dd::cpu {

static attn::Kernel pick_kernel() {
    switch (active_isa()) {
#if defined(DD_ARCH_X86)
    case Isa::Avx512: return attn::kernel_avx512();
    case Isa::Avx2: return attn::kernel_avx2();
#endif
#if defined(DD_ARCH_ARM64)
    case Isa::Neon: return attn::kernel_neon();
#endif
    default: return attn::kernel_scalar();
    }
}

static void check_args(const AttentionArgs& a) {
    if (a.batch < 0 || a.heads < 0 || a.lq < 0)
        fail("attention: batch, heads and lq must be >= 0 (got %lld, %lld, %lld)",
             (long long)a.batch, (long long)a.heads, (long long)a.lq);
    if (a.dim < 1) fail("attention: head dim must be >= 1 (got %lld)", (long long)a.dim);
    if (a.lk < 1) fail("attention: lk must be >= 1 (got %lld); softmax over no keys is undefined",
                       (long long)a.lk);
    if (!a.q.data || !a.k.data || !a.v.data || !a.out)
        fail("attention: q, k, v and out must all be non-null");
    if (!a.groups && a.n_groups != 1)
        fail("attention: n_groups is %lld but no groups table was given (expected n_groups 1)",
             (long long)a.n_groups);
    if (a.groups) {
        if (a.n_groups < 1) fail("attention: n_groups must be >= 1 (got %lld)", (long long)a.n_groups);
        for (int64_t i = 0; i < a.batch * a.n_groups; ++i)
            if (a.groups[i] < 0)
                fail("attention: groups[%lld] = %d, expected a kv batch index >= 0",
                     (long long)i, int(a.groups[i]));
    }
}

// Copies the keys and values of one (batch, head), all groups concatenated, into dense rows of
// `stride` floats (64-byte aligned). Strided K/V rows (a fused qkv row is 18 KB, one row per
// page) defeat the hardware prefetchers and the TLB; the copy costs one pass, the tiles then
// stream the dense rows many times.
static void pack_kv(const attn::KvSource& src, int64_t dim, int64_t stride, float* k, float* v) {
    for (int64_t g = 0; g < src.n_blocks; ++g)
        for (int64_t t = 0; t < src.lk; ++t) {
            const int64_t row = (g * src.lk + t) * stride;
            std::memcpy(k + row, src.k[g] + t * src.k_tok, size_t(dim) * sizeof(float));
            std::memcpy(v + row, src.v[g] + t * src.v_tok, size_t(dim) * sizeof(float));
        }
}

// Per-thread cap on the dense K/V copy; beyond it the kernels read the strided rows directly.
static constexpr size_t kMaxPackBytes = size_t(64) << 20;

void attention(const AttentionArgs& a) {
    check_args(a);
    if (a.batch == 0 || a.heads == 0 || a.lq == 0) return;

    const attn::Kernel kern = pick_kernel();
    const int64_t n_groups = a.groups ? a.n_groups : 1;
    const int64_t n_keys = n_groups * a.lk;
    const int64_t n_heads = a.batch * a.heads;
    const int64_t n_tiles = (a.lq + kern.tile_rows - 1) / kern.tile_rows;

    // Block base pointers of every (batch, head): the kernels never see the group table.
    std::vector<const float*> kbase(size_t(n_heads * n_groups)), vbase(kbase.size());
    for (int64_t b = 0; b < a.batch; ++b)
        for (int64_t h = 0; h < a.heads; ++h)
            for (int64_t g = 0; g < n_groups; ++g) {
                const int64_t kvb = a.groups ? a.groups[b * n_groups + g] : b;
                const size_t i = size_t((b * a.heads + h) * n_groups + g);
                kbase[i] = a.k.data + kvb * a.k.s_batch + h * a.k.s_head;
                vbase[i] = a.v.data + kvb * a.v.s_batch + h * a.v.s_head;
            }

    const int64_t stride = (a.dim + 15) / 16 * 16;
    const size_t pack_bytes = 2 * size_t(n_keys * stride) * sizeof(float);
    const bool pack = !getenv("NOPACK") && kern.dense_kv && (a.k.s_tok != a.dim || a.v.s_tok != a.dim) &&
                      pack_bytes <= kMaxPackBytes;

    // Work items are chunks of consecutive query tiles of one head, so a thread packs a head's
    // K/V at most once per chunk (and not at all when its previous chunk had the same head).
    // Packing and a tile's work both scale with lk, so 32 tiles per chunk keep the copy near
    // 2 % of the work for any lk; smaller chunks only when needed for >= 4 chunks per thread.
    const int64_t want = std::max<int64_t>(1, n_heads * n_tiles / (4 * int64_t(threads())));
    const int64_t chunk = std::max<int64_t>(1, std::min({want, int64_t(32), n_tiles}));
    const int64_t per_head = (n_tiles + chunk - 1) / chunk;
    const int64_t n_chunks = n_heads * per_head;

    // Scratch is allocated here, not inside the parallel region, so nothing there can throw.
    const int nt = int(std::max<int64_t>(1, std::min<int64_t>(threads(), n_chunks)));
    const size_t kslice = (kern.scratch_bytes(a.dim, n_keys) + 63) / 64 * 64;
    const size_t slice = kslice + (pack ? pack_bytes : 0);
    std::vector<unsigned char> scratch(slice * size_t(nt) + 64);
    unsigned char* base = scratch.data() + (64 - reinterpret_cast<uintptr_t>(scratch.data()) % 64) % 64;

#pragma omp parallel num_threads(nt)
    {
        unsigned char* mine = base + slice * size_t(omp_get_thread_num());
        const float* pk = reinterpret_cast<float*>(mine + kslice);
        const float* pv = pk + n_keys * stride;
        int64_t packed = -1;  // which (batch, head) pk/pv hold

        // Dynamic: cores may be busy with other work.
#pragma omp for schedule(dynamic, 1)
        for (int64_t ci = 0; ci < n_chunks; ++ci) {
            const int64_t bh = ci / per_head, b = bh / a.heads, h = bh % a.heads;
            attn::Tile t;
            t.kv = attn::KvSource{&kbase[size_t(bh * n_groups)], &vbase[size_t(bh * n_groups)],
                                  n_groups, a.lk, a.k.s_tok, a.v.s_tok};
            if (pack) {
                if (packed != bh)
                    pack_kv(t.kv, a.dim, stride, const_cast<float*>(pk), const_cast<float*>(pv));
                packed = bh;
                t.kv = attn::KvSource{&pk, &pv, 1, n_keys, stride, stride};
            }
            t.q_tok = a.q.s_tok;
            t.dim = a.dim;
            t.scale = a.scale;
            t.o_tok = a.o_s_tok;
            const int64_t first = (ci % per_head) * chunk, last = std::min(first + chunk, n_tiles);
            for (int64_t tile = first; tile < last; ++tile) {
                const int64_t i0 = tile * kern.tile_rows;
                t.q = a.q.data + b * a.q.s_batch + h * a.q.s_head + i0 * a.q.s_tok;
                t.out = a.out + b * a.o_s_batch + h * a.o_s_head + i0 * a.o_s_tok;
                t.rows = std::min(kern.tile_rows, a.lq - i0);
                kern.run(t, mine);
            }
        }
    }
}

} // namespace dd::cpu
