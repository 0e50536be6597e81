// Attention driver: checks arguments, packs strided K/V densely when that pays, resolves the kv
// group table into per-(head, batch) row pointers, and spreads (head, batch, query tile) work
// items over OpenMP threads. The maths lives in the per-ISA tile kernels (attention_<isa>.cpp).
#include <omp.h>

#include <algorithm>
#include <cstring>
#include <new>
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

// Scratch kept per calling thread and reused across calls: a fresh multi-megabyte allocation
// would be page-faulted in on every call, which costs as much as a small attention.
static unsigned char* reusable_scratch(size_t bytes) {
    static thread_local std::vector<unsigned char> buf;
    if (buf.size() < bytes + 64) {
        try {
            buf.resize(bytes + 64);
        } catch (const std::bad_alloc&) {
            fail("attention: out of memory allocating %zu bytes of scratch", bytes);
        }
    }
    const uintptr_t p = reinterpret_cast<uintptr_t>(buf.data());
    return buf.data() + (64 - p % 64) % 64;
}

// Strided K/V rows (a fused qkv row is 18 KB: one row per page) defeat the hardware prefetchers
// and the TLB, costing the SIMD kernels 20-40 %. So when rows are strided and each is read
// often enough, the driver first copies K/V into dense 64-byte aligned rows, a few heads at a
// time within this budget, shared by all threads.
static size_t g_pack_budget = size_t(32) << 20;
static constexpr size_t kMaxHeadPack = size_t(512) << 20;  // beyond: read the strided rows
static constexpr double kMinReuse = 4.0;                    // reads per row that pay for a copy

size_t attn::set_pack_budget(size_t bytes) {
    const size_t old = g_pack_budget;
    g_pack_budget = bytes;
    return old;
}

void attention(const AttentionArgs& a) {
    check_args(a);
    if (a.batch == 0 || a.heads == 0 || a.lq == 0) return;

    const attn::Kernel kern = pick_kernel();
    const int64_t ng = a.groups ? a.n_groups : 1;
    const int64_t n_keys = ng * a.lk;
    const int64_t n_tiles = (a.lq + kern.tile_rows - 1) / kern.tile_rows;

    // The kv batches the queries read: all of them without a table, else those it names.
    std::vector<int64_t> kv_ids;
    if (a.groups) {
        kv_ids.assign(a.groups, a.groups + a.batch * ng);
        std::sort(kv_ids.begin(), kv_ids.end());
        kv_ids.erase(std::unique(kv_ids.begin(), kv_ids.end()), kv_ids.end());
    } else {
        for (int64_t b = 0; b < a.batch; ++b) kv_ids.push_back(b);
    }
    const int64_t n_kv = int64_t(kv_ids.size());

    const int64_t stride = (a.dim + 15) / 16 * 16;
    const int64_t head_floats = n_kv * a.lk * stride;  // K (or V) of one head, packed
    const double reuse = double(n_tiles) * double(a.batch * ng) / double(n_kv);
    const bool pack = kern.dense_kv && (a.k.s_tok != a.dim || a.v.s_tok != a.dim) &&
                      reuse >= kMinReuse && 2 * size_t(head_floats) * sizeof(float) <= kMaxHeadPack;
    const int64_t round_heads =
        pack ? std::clamp<int64_t>(int64_t(g_pack_budget / (2 * size_t(head_floats) * sizeof(float))),
                                   1, a.heads)
             : a.heads;

    const int nt = int(std::max<int64_t>(1, std::min<int64_t>(threads(), a.batch * a.heads * n_tiles)));
    const size_t slice = (kern.scratch_bytes(a.dim, n_keys) + 63) / 64 * 64;
    const size_t pack_bytes = pack ? 2 * size_t(round_heads * head_floats) * sizeof(float) : 0;
    unsigned char* base = reusable_scratch(pack_bytes + slice * size_t(nt));
    float* pk = reinterpret_cast<float*>(base);   // K of the round's heads, then V
    float* pv = pk + round_heads * head_floats;
    unsigned char* kscratch = base + pack_bytes;

    std::vector<const float*> kbase(size_t(a.batch * round_heads * ng)), vbase(kbase.size());
    for (int64_t h0 = 0; h0 < a.heads; h0 += round_heads) {
        const int64_t nh = std::min(round_heads, a.heads - h0);

        // Block base pointers of every (head, batch, group) of this round, into the packed copy
        // or the caller's tensors: the kernels never see the group table.
        for (int64_t hh = 0; hh < nh; ++hh)
            for (int64_t b = 0; b < a.batch; ++b)
                for (int64_t g = 0; g < ng; ++g) {
                    const int64_t u = a.groups ? a.groups[b * ng + g] : b;
                    const size_t i = size_t((hh * a.batch + b) * ng + g);
                    if (pack) {
                        const int64_t slot = std::lower_bound(kv_ids.begin(), kv_ids.end(), u) - kv_ids.begin();
                        const int64_t off = hh * head_floats + slot * a.lk * stride;
                        kbase[i] = pk + off, vbase[i] = pv + off;
                    } else {
                        kbase[i] = a.k.data + u * a.k.s_batch + (h0 + hh) * a.k.s_head;
                        vbase[i] = a.v.data + u * a.v.s_batch + (h0 + hh) * a.v.s_head;
                    }
                }

#pragma omp parallel num_threads(nt)
        {
            if (pack) {
                // One item per (head, kv batch, block of 256 rows), so one long head splits too.
                const int64_t row_blocks = (a.lk + 255) / 256;
#pragma omp for schedule(dynamic, 1)
                for (int64_t it = 0; it < nh * n_kv * row_blocks; ++it) {
                    const int64_t hh = it / (n_kv * row_blocks), slot = it / row_blocks % n_kv;
                    const int64_t t0 = it % row_blocks * 256, t1 = std::min(t0 + 256, a.lk);
                    const int64_t u = kv_ids[size_t(slot)];
                    const float* ks = a.k.data + u * a.k.s_batch + (h0 + hh) * a.k.s_head;
                    const float* vs = a.v.data + u * a.v.s_batch + (h0 + hh) * a.v.s_head;
                    float* kd = pk + hh * head_floats + slot * a.lk * stride;
                    float* vd = pv + hh * head_floats + slot * a.lk * stride;
                    for (int64_t t = t0; t < t1; ++t) {
                        std::memcpy(kd + t * stride, ks + t * a.k.s_tok, size_t(a.dim) * sizeof(float));
                        std::memcpy(vd + t * stride, vs + t * a.v.s_tok, size_t(a.dim) * sizeof(float));
                    }
                }
            }

            // Tiles of one (head, batch) are consecutive, so threads working side by side share
            // its K/V in cache; dynamic scheduling copes with cores busy elsewhere.
            unsigned char* mine = kscratch + slice * size_t(omp_get_thread_num());
#pragma omp for schedule(dynamic, 1)
            for (int64_t it = 0; it < nh * a.batch * n_tiles; ++it) {
                const int64_t hb = it / n_tiles, tile = it % n_tiles;
                const int64_t hh = hb / a.batch, b = hb % a.batch, h = h0 + hh;
                const int64_t i0 = tile * kern.tile_rows;
                attn::Tile t;
                t.q = a.q.data + b * a.q.s_batch + h * a.q.s_head + i0 * a.q.s_tok;
                t.q_tok = a.q.s_tok;
                t.rows = std::min(kern.tile_rows, a.lq - i0);
                t.dim = a.dim;
                t.scale = a.scale;
                t.kv = attn::KvSource{&kbase[size_t(hb * ng)], &vbase[size_t(hb * ng)], ng, a.lk,
                                      pack ? stride : a.k.s_tok, pack ? stride : a.v.s_tok};
                t.out = a.out + b * a.o_s_batch + h * a.o_s_head + i0 * a.o_s_tok;
                t.o_tok = a.o_s_tok;
                kern.run(t, mine);
            }
        }
    }
}

} // namespace dd::cpu
