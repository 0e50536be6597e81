// Flash-attention tile kernel, written once over a SIMD traits type V and instantiated by each
// ISA file (attention_avx2.cpp, attention_avx512.cpp, attention_neon.cpp) with its own traits.
// No intrinsics here: everything vector goes through V, and everything is a template, so each
// ISA's instantiation is private to its own translation unit.
//
// Layout: the kernel works transposed, vectorised over the query rows of the tile. With
// Qt[c][i] (the tile's queries, packed once), scores S[j][i] = sum_c K[j][c] * Qt[c][i] take K
// elements as broadcast scalars straight from K's rows (any stride), the row max / sum of the
// online softmax are plain vertical vector ops, and Ot[c][i] += V[j][c] * P[j][i] again
// broadcasts from V's rows. So K and V are never transposed; only Q (once per tile) and O
// (once at the end) are. (The driver may still copy strided K/V rows densely, for the TLB.)
// Per key tile the register blocks do RK*C (S) and RD*C (O) FMAs per load group, and nothing
// of size lq x lk exists: S is one BC x BR tile.
//
// V must provide: vec, W (lanes), C (vectors per query tile), BC (keys per key tile), RK (keys
// per S register block), RD (dims per O register block), and static zero, load, store, bcast,
// fma, mul, sub, add, max, exp2 (any x) and exp2_le0 (finite x <= 0, may skip range checks).
#pragma once
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "attention_impl.h"

namespace dd::cpu::attn {

template <class V>
struct FlashTile {
    using vec = typename V::vec;
    static constexpr int W = V::W, C = V::C;
    static constexpr int64_t BR = int64_t(W) * C;  // query rows per tile
    static constexpr int64_t BC = V::BC;           // keys per key tile

    // Scratch layout (floats unless noted): Qt[dim][BR], Ot[dim][BR], S[BC][BR], m, m_prev, l,
    // alpha [BR], then BC k-row and BC v-row pointers. BR is a multiple of 16 floats, so every
    // block starts 64-byte aligned.
    static size_t scratch_bytes(int64_t dim, int64_t) {
        return size_t(2 * dim * BR + BC * BR + 4 * BR) * sizeof(float) +
               size_t(2 * BC) * sizeof(const float*);
    }

    // S[r][:] = K row r . Qt for R key rows, accumulated in registers over dim; also folds the
    // rows into the running max m.
    template <int R>
    static void scores(const float* qt, int64_t dim, const float* const* kr, float* s, float* m) {
        // The first product initialises the accumulators (dim >= 1): no zeroing, and no
        // zero-trip path that would keep them in memory.
        vec acc[R][C], q0[C];
        for (int v = 0; v < C; ++v) q0[v] = V::load(qt + v * W);
        for (int r = 0; r < R; ++r) {
            const vec b = V::bcast(kr[r]);
            for (int v = 0; v < C; ++v) acc[r][v] = V::mul(b, q0[v]);
        }
        for (int64_t c = 1; c < dim; ++c) {
            vec q[C];
            for (int v = 0; v < C; ++v) q[v] = V::load(qt + c * BR + v * W);
            for (int r = 0; r < R; ++r) {
                const vec b = V::bcast(kr[r] + c);
                for (int v = 0; v < C; ++v) acc[r][v] = V::fma(b, q[v], acc[r][v]);
            }
        }
        for (int v = 0; v < C; ++v) {
            vec mx = V::load(m + v * W);
            for (int r = 0; r < R; ++r) {
                V::store(s + r * BR + v * W, acc[r][v]);
                mx = V::max(mx, acc[r][v]);
            }
            V::store(m + v * W, mx);
        }
    }

    // Ot[c0 + r][:] = Ot[c0 + r][:] * alpha + sum_j V[j][c0 + r] * P[j][:] for R dims.
    template <int R>
    static void accumulate(const float* p, int64_t nb, const float* const* vr, int64_t c0,
                           const float* alpha, float* ot) {
        vec acc[R][C];
        for (int v = 0; v < C; ++v) {
            const vec a = V::load(alpha + v * W);
            for (int r = 0; r < R; ++r) acc[r][v] = V::mul(V::load(ot + r * BR + v * W), a);
        }
        for (int64_t j = 0; j < nb; ++j) {
            vec pj[C];
            for (int v = 0; v < C; ++v) pj[v] = V::load(p + j * BR + v * W);
            const float* vj = vr[j] + c0;
            for (int r = 0; r < R; ++r) {
                const vec b = V::bcast(vj + r);
                for (int v = 0; v < C; ++v) acc[r][v] = V::fma(b, pj[v], acc[r][v]);
            }
        }
        for (int r = 0; r < R; ++r)
            for (int v = 0; v < C; ++v) V::store(ot + r * BR + v * W, acc[r][v]);
    }

    // Remainder blocks: n < RK rows (or RD dims) dispatch to the matching instantiation.
    template <int R = V::RK>
    static void scores_n(int n, const float* qt, int64_t dim, const float* const* kr, float* s,
                         float* m) {
        if constexpr (R > 0) {
            if (n == R) return scores<R>(qt, dim, kr, s, m);
            scores_n<R - 1>(n, qt, dim, kr, s, m);
        }
    }
    template <int R = V::RD>
    static void accumulate_n(int n, const float* p, int64_t nb, const float* const* vr, int64_t c0,
                             const float* alpha, float* ot) {
        if constexpr (R > 0) {
            if (n == R) return accumulate<R>(p, nb, vr, c0, alpha, ot);
            accumulate_n<R - 1>(n, p, nb, vr, c0, alpha, ot);
        }
    }

    // Row pointers of keys [j0, j0 + n) of the concatenated blocks; a key tile may straddle two.
    static void key_rows(const KvSource& kv, int64_t j0, int64_t n, const float** kr,
                         const float** vr) {
        int64_t g = j0 / kv.lk, r = j0 % kv.lk;
        for (int64_t i = 0; i < n; ++i) {
            kr[i] = kv.k[g] + r * kv.k_tok;
            vr[i] = kv.v[g] + r * kv.v_tok;
            if (++r == kv.lk) r = 0, ++g;
        }
    }

    // Online softmax after one key tile of nb rows, in base 2 (Q carries log2 e); m already holds
    // the new running max: alpha = 2^(m_prev - m) rescales the old sum and accumulator, and
    // S := 2^(S - m). S - m is finite and <= 0, which lets exp2_le0 skip its range clamp.
    static void softmax_step(float* s, int64_t nb, const float* m, const float* m_prev, float* l,
                             float* alpha) {
        vec mx[C], sum[C];
        for (int v = 0; v < C; ++v) mx[v] = V::load(m + v * W), sum[v] = V::zero();
        for (int64_t j = 0; j < nb; ++j)  // C independent chains per row, for ILP
            for (int v = 0; v < C; ++v) {
                const vec p = V::exp2_le0(V::sub(V::load(s + j * BR + v * W), mx[v]));
                V::store(s + j * BR + v * W, p);
                sum[v] = V::add(sum[v], p);
            }
        for (int v = 0; v < C; ++v) {
            const vec a = V::exp2(V::sub(V::load(m_prev + v * W), mx[v]));  // m_prev may be -inf
            V::store(alpha + v * W, a);
            V::store(l + v * W, V::fma(V::load(l + v * W), a, sum[v]));
        }
    }

    static void run(const Tile& t, void* scratch) {
        const int64_t d = t.dim;
        float* qt = static_cast<float*>(scratch);
        float* ot = qt + d * BR;
        float* s = ot + d * BR;
        float* m = s + BC * BR;
        float* m_prev = m + BR;
        float* l = m_prev + BR;
        float* alpha = l + BR;
        const float** kr = reinterpret_cast<const float**>(alpha + BR);
        const float** vr = kr + BC;

        // Pack Q transposed, pre-scaled so scores come out in log2 units; pad rows are zero.
        const float qs = t.scale * 1.44269504088896341f;
        for (int64_t c = 0; c < d; ++c) {
            for (int64_t i = 0; i < t.rows; ++i) qt[c * BR + i] = t.q[i * t.q_tok + c] * qs;
            for (int64_t i = t.rows; i < BR; ++i) qt[c * BR + i] = 0.0f;
        }
        for (int64_t i = 0; i < d * BR; ++i) ot[i] = 0.0f;
        for (int64_t i = 0; i < BR; ++i) m[i] = -INFINITY, l[i] = 0.0f;

        const int64_t nk = t.kv.n_blocks * t.kv.lk;
        for (int64_t j0 = 0; j0 < nk; j0 += BC) {
            const int64_t nb = nk - j0 < BC ? nk - j0 : BC;
            key_rows(t.kv, j0, nb, kr, vr);
            for (int64_t i = 0; i < BR; ++i) m_prev[i] = m[i];
            int64_t j = 0;
            for (; j + V::RK <= nb; j += V::RK) scores<V::RK>(qt, d, kr + j, s + j * BR, m);
            if (j < nb) scores_n(int(nb - j), qt, d, kr + j, s + j * BR, m);
            softmax_step(s, nb, m, m_prev, l, alpha);
            int64_t c = 0;
            for (; c + V::RD <= d; c += V::RD) accumulate<V::RD>(s, nb, vr, c, alpha, ot + c * BR);
            if (c < d) accumulate_n(int(d - c), s, nb, vr, c, alpha, ot + c * BR);
        }

        // Normalise and write back transposed.
        for (int64_t i = 0; i < t.rows; ++i) l[i] = 1.0f / l[i];
        for (int64_t i = 0; i < t.rows; ++i) {
            float* o = t.out + i * t.o_tok;
            for (int64_t c = 0; c < d; ++c) o[c] = ot[c * BR + i] * l[i];
        }
    }
};

} // namespace dd::cpu::attn
