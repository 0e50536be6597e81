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
        if (a.n_groups < 1)
            fail("attention: n_groups must be >= 1 (got %lld)", (long long)a.n_groups);
        for (int64_t i = 0; i < a.batch * a.n_groups; ++i)
            if (a.groups[i] < 0)
                fail("attention: groups[%lld] = %d, expected a kv batch index >= 0",
                     (long long)i, int(a.groups[i]));
    }
}

// Scratch: up to kKeepBytes is kept per calling thread and reused across calls, because a fresh
// multi-megabyte allocation is page-faulted in on every call, which costs as much as a small
// attention; larger requests get memory of their own, freed with the object.
class Scratch {
public:
    unsigned char* get(size_t bytes) {
        static thread_local std::vector<unsigned char> kept;
        std::vector<unsigned char>& buf = bytes <= kKeepBytes ? kept : own_;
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

private:
    static constexpr size_t kKeepBytes = size_t(48) << 20;
    std::vector<unsigned char> own_;
};

// Strided K/V rows (a fused qkv row is 18 KB: one row per page) defeat the hardware prefetchers
// and the TLB, costing the SIMD kernels 20-40 %. So when rows are strided and each is read
// often enough, the driver first copies K/V into dense 64-byte aligned rows, in one of two ways:
//  - Private: when the tokens of one (batch, head) are small (local attention: 721 keys), each
//    thread copies the (batch, head) it is about to run into its own buffer, which stays in its
//    L2 for all that head's query tiles; copies spread over the run instead of a copy phase.
//  - Shared: otherwise (global attention, gathered groups), all threads copy a few heads at a
//    time into one buffer within g_pack_budget, then run those heads' tiles; every kv row is
//    copied once, whatever the groups table repeats.
enum class Pack { None, Private, Shared };

static size_t g_pack_budget = size_t(32) << 20;
static constexpr size_t kMaxHeadPack = size_t(256) << 20;  // beyond: read the strided rows
static constexpr size_t kMaxPrivate = size_t(1) << 20;     // per-thread copy fits in L2
static constexpr double kMinReuse = 4.0;                    // reads per row that pay for a copy

size_t attn::set_pack_budget(size_t bytes) {
    const size_t old = g_pack_budget;
    g_pack_budget = bytes;
    return old;
}

namespace {

// What one call does, decided before any work starts.
struct Plan {
    attn::Kernel kern;
    int64_t ng = 1;               // groups per query batch
    int64_t n_tiles = 0;          // query tiles per (batch, head)
    int nt = 1;                   // threads
    Pack pack = Pack::None;
    int64_t stride = 0;           // packed row stride (floats), 64-byte multiple
    std::vector<int64_t> kv_ids;  // Shared: the kv batches the queries read, sorted
    int64_t head_floats = 0;      // Shared: packed K (or V) of one head, all of kv_ids
    int64_t round_heads = 0;      // Shared: heads per round

    int64_t slot(int64_t kv_batch) const {
        return std::lower_bound(kv_ids.begin(), kv_ids.end(), kv_batch) - kv_ids.begin();
    }
};

Plan make_plan(const AttentionArgs& a) {
    Plan p;
    p.kern = pick_kernel();
    p.ng = a.groups ? a.n_groups : 1;
    p.n_tiles = (a.lq + p.kern.tile_rows - 1) / p.kern.tile_rows;
    const int64_t n_heads = a.batch * a.heads;
    p.nt = int(std::clamp<int64_t>(n_heads * p.n_tiles, 1, threads()));
    p.stride = (a.dim + 15) / 16 * 16;

    if (a.groups) {
        p.kv_ids.assign(a.groups, a.groups + a.batch * p.ng);
        std::sort(p.kv_ids.begin(), p.kv_ids.end());
        p.kv_ids.erase(std::unique(p.kv_ids.begin(), p.kv_ids.end()), p.kv_ids.end());
    } else {
        for (int64_t b = 0; b < a.batch; ++b) p.kv_ids.push_back(b);
    }
    const int64_t n_kv = int64_t(p.kv_ids.size());
    p.head_floats = n_kv * a.lk * p.stride;
    const size_t head_bytes = 2 * size_t(p.head_floats) * sizeof(float);
    const size_t private_bytes = 2 * size_t(p.ng * a.lk * p.stride) * sizeof(float);
    const double reuse = double(p.n_tiles) * double(a.batch * p.ng) / double(n_kv);

    const bool strided = a.k.s_tok != a.dim || a.v.s_tok != a.dim;
    if (!p.kern.dense_kv || !strided || reuse < kMinReuse || head_bytes > kMaxHeadPack)
        p.pack = Pack::None;
    else if (private_bytes <= kMaxPrivate && p.n_tiles >= kMinReuse && n_heads >= 2 * p.nt)
        p.pack = Pack::Private;
    else
        p.pack = Pack::Shared;
    p.round_heads = p.pack == Pack::Shared
                        ? std::clamp<int64_t>(int64_t(g_pack_budget / head_bytes), 1, a.heads)
                        : a.heads;
    return p;
}

// Copies rows [t0, t1) of (kv batch u, head h) to k/v rows of `stride` floats.
void copy_rows(const AttentionArgs& a, int64_t u, int64_t h, int64_t t0, int64_t t1,
               int64_t stride, float* k, float* v) {
    const float* ks = a.k.data + u * a.k.s_batch + h * a.k.s_head;
    const float* vs = a.v.data + u * a.v.s_batch + h * a.v.s_head;
    for (int64_t t = t0; t < t1; ++t) {
        std::memcpy(k + t * stride, ks + t * a.k.s_tok, size_t(a.dim) * sizeof(float));
        std::memcpy(v + t * stride, vs + t * a.v.s_tok, size_t(a.dim) * sizeof(float));
    }
}

// Runs query tile `tile` of (batch b, head h) against the given K/V blocks.
void run_tile(const AttentionArgs& a, const Plan& p, int64_t b, int64_t h, int64_t tile,
              const attn::KvSource& kv, void* scratch) {
    const int64_t i0 = tile * p.kern.tile_rows;
    attn::Tile t;
    t.q = a.q.data + b * a.q.s_batch + h * a.q.s_head + i0 * a.q.s_tok;
    t.q_tok = a.q.s_tok;
    t.rows = std::min(p.kern.tile_rows, a.lq - i0);
    t.dim = a.dim;
    t.scale = a.scale;
    t.kv = kv;
    t.out = a.out + b * a.o_s_batch + h * a.o_s_head + i0 * a.o_s_tok;
    t.o_tok = a.o_s_tok;
    p.kern.run(t, scratch);
}

// Pack::None and Pack::Private: one parallel loop over (head, batch, tile) or, when private,
// over whole (head, batch) items, each copied into the thread's buffer first.
// Per thread, scratch holds `slice` bytes: the kernel's `kernel_bytes`, then the private copy.
void run_direct(const AttentionArgs& a, const Plan& p, unsigned char* scratch, size_t slice,
                size_t kernel_bytes) {
    const bool priv = p.pack == Pack::Private;
    const int64_t n_keys = p.ng * a.lk;
    const int64_t per_item = priv ? p.n_tiles : 1;
    const int64_t n_items = a.heads * a.batch * p.n_tiles / per_item;
    std::vector<const float*> kbase(size_t(a.heads * a.batch * p.ng)), vbase(kbase.size());
    for (int64_t h = 0; h < a.heads; ++h)
        for (int64_t b = 0; b < a.batch; ++b)
            for (int64_t g = 0; g < p.ng; ++g) {
                const int64_t u = a.groups ? a.groups[b * p.ng + g] : b;
                const size_t i = size_t((h * a.batch + b) * p.ng + g);
                kbase[i] = a.k.data + u * a.k.s_batch + h * a.k.s_head;
                vbase[i] = a.v.data + u * a.v.s_batch + h * a.v.s_head;
            }

#pragma omp parallel num_threads(p.nt)
    {
        unsigned char* mine = scratch + slice * size_t(omp_get_thread_num());
        float* const pk = reinterpret_cast<float*>(mine + kernel_bytes);
        float* const pv = pk + n_keys * p.stride;
        const float* kv_k = pk;
        const float* kv_v = pv;
        // Tiles of one (head, batch) are consecutive, so threads working side by side share
        // its K/V in cache; dynamic scheduling copes with cores busy elsewhere.
#pragma omp for schedule(dynamic, 1)
        for (int64_t it = 0; it < n_items; ++it) {
            const int64_t hb = it * per_item / p.n_tiles, h = hb / a.batch, b = hb % a.batch;
            attn::KvSource kv{&kbase[size_t(hb * p.ng)], &vbase[size_t(hb * p.ng)], p.ng, a.lk,
                              a.k.s_tok, a.v.s_tok};
            if (priv) {
                for (int64_t g = 0; g < p.ng; ++g)
                    copy_rows(a, a.groups ? a.groups[b * p.ng + g] : b, h, 0, a.lk, p.stride,
                              pk + g * a.lk * p.stride, pv + g * a.lk * p.stride);
                kv = attn::KvSource{&kv_k, &kv_v, 1, n_keys, p.stride, p.stride};
            }
            for (int64_t tile = it * per_item % p.n_tiles, n = 0; n < per_item; ++n, ++tile)
                run_tile(a, p, b, h, tile, kv, mine);
        }
    }
}

// Pack::Shared: rounds of round_heads heads; all threads copy a round's K/V, then run its tiles.
void run_shared(const AttentionArgs& a, const Plan& p, unsigned char* scratch, size_t slice,
                float* pk) {
    float* pv = pk + p.round_heads * p.head_floats;
    const int64_t n_kv = int64_t(p.kv_ids.size());
    std::vector<const float*> kbase(size_t(p.round_heads * a.batch * p.ng)), vbase(kbase.size());
    for (int64_t h0 = 0; h0 < a.heads; h0 += p.round_heads) {
        const int64_t nh = std::min(p.round_heads, a.heads - h0);
        for (int64_t hh = 0; hh < nh; ++hh)
            for (int64_t b = 0; b < a.batch; ++b)
                for (int64_t g = 0; g < p.ng; ++g) {
                    const int64_t u = a.groups ? a.groups[b * p.ng + g] : b;
                    const int64_t off = hh * p.head_floats + p.slot(u) * a.lk * p.stride;
                    const size_t i = size_t((hh * a.batch + b) * p.ng + g);
                    kbase[i] = pk + off, vbase[i] = pv + off;
                }

#pragma omp parallel num_threads(p.nt)
        {
            // Items of 256 rows, so that one long head is copied by all threads.
            const int64_t blocks = (a.lk + 255) / 256;
#pragma omp for schedule(dynamic, 1)
            for (int64_t it = 0; it < nh * n_kv * blocks; ++it) {
                const int64_t hh = it / (n_kv * blocks), slot = it / blocks % n_kv;
                const int64_t t0 = it % blocks * 256;
                const int64_t off = hh * p.head_floats + slot * a.lk * p.stride;
                copy_rows(a, p.kv_ids[size_t(slot)], h0 + hh, t0, std::min(t0 + 256, a.lk),
                          p.stride, pk + off, pv + off);
            }

            unsigned char* mine = scratch + slice * size_t(omp_get_thread_num());
#pragma omp for schedule(dynamic, 1)
            for (int64_t it = 0; it < nh * a.batch * p.n_tiles; ++it) {
                const int64_t hb = it / p.n_tiles, b = hb % a.batch;
                const attn::KvSource kv{&kbase[size_t(hb * p.ng)], &vbase[size_t(hb * p.ng)],
                                        p.ng, a.lk, p.stride, p.stride};
                run_tile(a, p, b, h0 + hb / a.batch, it % p.n_tiles, kv, mine);
            }
        }
    }
}

} // namespace

void attention(const AttentionArgs& a) {
    check_args(a);
    if (a.batch == 0 || a.heads == 0 || a.lq == 0) return;
    const Plan p = make_plan(a);

    // Everything is allocated here, not inside the parallel regions, so nothing there throws.
    // Per thread: kernel scratch, then (Pack::Private) its K/V copy; Pack::Shared adds one
    // buffer for a round of heads.
    const int64_t n_keys = p.ng * a.lk;
    const size_t kernel_bytes = (p.kern.scratch_bytes(a.dim, n_keys) + 63) / 64 * 64;
    size_t slice = kernel_bytes;
    if (p.pack == Pack::Private) slice += 2 * size_t(n_keys * p.stride) * sizeof(float);
    const size_t shared = p.pack == Pack::Shared
                              ? 2 * size_t(p.round_heads * p.head_floats) * sizeof(float)
                              : 0;
    Scratch mem;
    unsigned char* base = mem.get(shared + slice * size_t(p.nt));
    if (p.pack == Pack::Shared)
        run_shared(a, p, base + shared, slice, reinterpret_cast<float*>(base));
    else
        run_direct(a, p, base, slice, kernel_bytes);
}

} // namespace dd::cpu
