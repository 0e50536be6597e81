// Attention kernel against a naive double-precision softmax reference, on every SIMD path this
// CPU has; plus the accuracy of the fast exp approximations the SIMD paths use.
#include <doctest/doctest.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "tensor/cpu/attention_impl.h"
#include "tensor/cpu/kernels.h"
#include "tensor/cpu/vexp.h"
#include "tensor/error.h"

using namespace dd::cpu;

namespace {

std::vector<Isa> available_isas() {
    std::vector<Isa> v;
    for (Isa i : {Isa::Scalar, Isa::Avx2, Isa::Avx512, Isa::Neon})
        if (isa_supported(i)) v.push_back(i);
    return v;
}

// Restores the process-wide ISA, thread count and K/V pack budget when a test ends.
struct KernelState {
    size_t budget = attn::set_pack_budget(size_t(32) << 20);
    ~KernelState() {
        set_isa(best_isa());
        set_threads(0);
        attn::set_pack_budget(budget);
    }
};

struct Case {
    const char* name;
    int64_t batch, heads, lq, lk, dim;
    bool fused = false;            // q, k, v interleaved per token like a fused qkv projection
    int64_t out_pad = 0;           // extra floats per output token (out is (b, tok, h, d) + pad)
    float q_gain = 1.0f;           // scales q to push logits far from 0
    int64_t kv_batch = 0;          // grouped: number of kv images (0 = batch, no table)
    std::vector<int32_t> groups;   // grouped: batch x n_groups kv image indices

    Case(const char* n, int64_t b, int64_t h, int64_t q, int64_t k, int64_t d)
        : name(n), batch(b), heads(h), lq(q), lk(k), dim(d) {}
    Case& with_fused() { fused = true; return *this; }
    Case& with_out_pad(int64_t p) { out_pad = p; return *this; }
    Case& with_q_gain(float g) { q_gain = g; return *this; }
};

struct Buffers {
    std::vector<float> qbuf, kbuf, vbuf, obuf;
    AttentionArgs a;
};

// Lays the case out in memory with the strides it asks for and fills it with random values.
Buffers make(const Case& c, uint32_t seed) {
    Buffers B;
    AttentionArgs& a = B.a;
    const int64_t kvb = c.kv_batch ? c.kv_batch : c.batch;
    const int64_t hd = c.heads * c.dim;
    a.batch = c.batch, a.heads = c.heads, a.lq = c.lq, a.lk = c.lk, a.dim = c.dim;
    a.scale = 1.0f / std::sqrt(float(c.dim));
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    auto fill = [&](std::vector<float>& v, int64_t n, float gain) {
        v.resize(size_t(n));
        for (float& x : v) x = u(rng) * gain;
    };
    if (c.fused && !c.kv_batch && c.lq == c.lk) {
        // One buffer (batch, tok, [q | k | v], heads, dim), as a qkv projection writes it.
        fill(B.qbuf, c.batch * c.lq * 3 * hd, 1.0f);
        for (int64_t t = 0; t < c.batch * c.lq; ++t)
            for (int64_t i = 0; i < hd; ++i) B.qbuf[size_t(t * 3 * hd + i)] *= c.q_gain;
        const AttnView base{B.qbuf.data(), c.lq * 3 * hd, c.dim, 3 * hd};
        a.q = base;
        a.k = base, a.k.data += hd;
        a.v = base, a.v.data += 2 * hd;
    } else if (c.fused) {
        // q alone (batch, tok, heads, dim); k/v interleaved (kv_batch, tok, [k | v], heads, dim).
        fill(B.qbuf, c.batch * c.lq * hd, c.q_gain);
        fill(B.kbuf, kvb * c.lk * 2 * hd, 1.0f);
        a.q = AttnView{B.qbuf.data(), c.lq * hd, c.dim, hd};
        a.k = AttnView{B.kbuf.data(), c.lk * 2 * hd, c.dim, 2 * hd};
        a.v = a.k, a.v.data += hd;
    } else {
        // Separate contiguous (batch, heads, tok, dim) tensors.
        fill(B.qbuf, c.batch * hd * c.lq, c.q_gain);
        fill(B.kbuf, kvb * hd * c.lk, 1.0f);
        fill(B.vbuf, kvb * hd * c.lk, 1.0f);
        a.q = AttnView{B.qbuf.data(), hd * c.lq, c.lq * c.dim, c.dim};
        a.k = AttnView{B.kbuf.data(), hd * c.lk, c.lk * c.dim, c.dim};
        a.v = AttnView{B.vbuf.data(), hd * c.lk, c.lk * c.dim, c.dim};
    }
    if (c.kv_batch) {
        a.groups = c.groups.data();
        a.n_groups = int64_t(c.groups.size()) / c.batch;
    }
    const int64_t otok = hd + c.out_pad;
    B.obuf.assign(size_t(c.batch * c.lq * otok), std::nanf(""));
    a.out = B.obuf.data();
    a.o_s_batch = c.lq * otok, a.o_s_head = c.dim, a.o_s_tok = otok;
    return B;
}

// Naive softmax(q k^T * scale) v in double for one query row; returns the row's max |value|.
double reference_row(const AttentionArgs& a, int64_t b, int64_t h, int64_t i,
                     std::vector<double>& o) {
    const int64_t ng = a.groups ? a.n_groups : 1;
    const float* q = a.q.data + b * a.q.s_batch + h * a.q.s_head + i * a.q.s_tok;
    std::vector<double> s;
    std::vector<const float*> vrows;
    for (int64_t g = 0; g < ng; ++g) {
        const int64_t kb = a.groups ? a.groups[b * ng + g] : b;
        for (int64_t t = 0; t < a.lk; ++t) {
            const float* k = a.k.data + kb * a.k.s_batch + h * a.k.s_head + t * a.k.s_tok;
            double dot = 0;
            for (int64_t c = 0; c < a.dim; ++c) dot += double(q[c]) * double(k[c]);
            s.push_back(dot * double(a.scale));
            vrows.push_back(a.v.data + kb * a.v.s_batch + h * a.v.s_head + t * a.v.s_tok);
        }
    }
    double mx = -INFINITY, sum = 0;
    for (double x : s) mx = std::max(mx, x);
    o.assign(size_t(a.dim), 0.0);
    for (size_t j = 0; j < s.size(); ++j) {
        const double p = std::exp(s[j] - mx);
        sum += p;
        for (int64_t c = 0; c < a.dim; ++c) o[size_t(c)] += p * vrows[j][c];
    }
    double rmax = 0;
    for (double& x : o) x /= sum, rmax = std::max(rmax, std::fabs(x));
    return rmax;
}

// Max over rows of max|out - ref| / max|ref| of the row; also checks padding stays untouched.
double max_rel_error(const Case& c, const Buffers& B) {
    const AttentionArgs& a = B.a;
    std::vector<double> ref;
    double worst = 0;
    for (int64_t b = 0; b < a.batch; ++b)
        for (int64_t h = 0; h < a.heads; ++h)
            for (int64_t i = 0; i < a.lq; ++i) {
                const double scale = std::max(reference_row(a, b, h, i, ref), 1e-30);
                const float* o = a.out + b * a.o_s_batch + h * a.o_s_head + i * a.o_s_tok;
                for (int64_t d = 0; d < a.dim; ++d) {
                    const double e = std::fabs(double(o[d]) - ref[size_t(d)]) / scale;
                    worst = std::isnan(e) ? INFINITY : std::max(worst, e);
                }
            }
    for (int64_t t = 0; t < a.batch * a.lq; ++t)
        for (int64_t p = 0; p < c.out_pad; ++p)
            if (!std::isnan(B.obuf[size_t(t * a.o_s_tok + c.heads * c.dim + p)])) return INFINITY;
    return worst;
}

std::vector<Case> cases() {
    std::vector<Case> v;
    v.push_back(Case("1x1 tokens, dim 12", 1, 1, 1, 1, 12));
    v.push_back(Case("lq 1", 2, 3, 1, 100, 64));
    v.push_back(Case("lk 1", 1, 2, 100, 1, 64));
    v.push_back(Case("ragged lq/lk, fused qkv", 2, 3, 131, 131, 64).with_fused());
    v.push_back(Case("lq != lk, out strides", 2, 2, 67, 203, 64).with_out_pad(5));
    v.push_back(Case("dim 12 (tiny models)", 3, 2, 50, 70, 12).with_fused());
    v.push_back(Case("dim 96 (CameraEnc)", 1, 16, 24, 24, 96).with_fused());
    v.push_back(Case("odd dim 7", 1, 2, 33, 65, 7));
    v.push_back(Case("logits ~ +-80", 1, 2, 70, 150, 64).with_fused().with_q_gain(240.0f));
    v.push_back(Case("longer sequence", 1, 1, 300, 1000, 64).with_fused());
    v.push_back(Case("fused q and kv buffers, lq != lk", 2, 3, 200, 150, 64).with_fused());
    // Grouped like the adapter's constrained attention: 12 kv images, each query image sees 6 of
    // them in a ragged order (one table repeats an image: the concatenation simply has it twice).
    Case g = Case("grouped kv, 12 images x 6 groups", 12, 2, 29, 37, 64).with_fused();
    g.with_out_pad(3);
    g.kv_batch = 12;
    std::mt19937 rng(7);
    for (int b = 0; b < 12; ++b) {
        std::vector<int32_t> imgs(12);
        for (int i = 0; i < 12; ++i) imgs[size_t(i)] = i;
        std::shuffle(imgs.begin(), imgs.end(), rng);
        if (b == 5) imgs[3] = imgs[1];
        g.groups.insert(g.groups.end(), imgs.begin(), imgs.begin() + 6);
    }
    v.push_back(g);
    // Only kv images 1, 3 and 4 of 5 are used: packing must map them, not assume all.
    Case g2 = Case("grouped kv, sparse table", 3, 2, 100, 40, 64).with_fused();
    g2.kv_batch = 5;
    g2.groups = {4, 1, 3, 1, 1, 4, 3, 4, 1};
    v.push_back(g2);
    Case g1("grouped kv, lk 1 per group", 4, 1, 5, 1, 12);
    g1.kv_batch = 3;
    g1.groups = {2, 0, 1, 1, 0, 2, 0, 0, 0, 2, 2, 1};
    v.push_back(g1);
    return v;
}

} // namespace

TEST_CASE("attention matches a double-precision reference on every SIMD path") {
    KernelState restore;
    const std::vector<Case> cs = cases();
    for (Isa isa : available_isas()) {
        set_isa(isa);
        for (int nt : {1, 2}) {
            set_threads(nt);
            // The default budget packs strided K/V several heads at a time; 1 byte forces one
            // head per round.
            for (size_t budget : {size_t(32) << 20, size_t(1)}) {
                attn::set_pack_budget(budget);
                uint32_t seed = 1;
                for (const Case& c : cs) {
                    Buffers B = make(c, seed++);
                    attention(B.a);
                    const double err = max_rel_error(c, B);
                    // Logits near +-80 carry fp32 rounding of the scores (~80 * 2^-24 *
                    // sqrt(dim)) into the exponent, so they cannot meet the plain tolerance.
                    const double tol = c.q_gain > 1.0f ? 1e-4 : 1e-5;
                    INFO(std::string(isa_name(isa)), " threads ", nt, " budget ", budget, ": ",
                         std::string(c.name), " err ", err);
                    CHECK(err <= tol);
                }
            }
        }
    }
}

TEST_CASE("attention rejects bad arguments with dd::Error") {
    Case c("ok", 2, 1, 4, 4, 8);
    Buffers B = make(c, 3);
    CHECK_NOTHROW(attention(B.a));
    auto bad = [&](auto edit) {
        AttentionArgs a = B.a;
        edit(a);
        CHECK_THROWS_AS(attention(a), dd::Error);
    };
    bad([](AttentionArgs& a) { a.lk = 0; });
    bad([](AttentionArgs& a) { a.dim = 0; });
    bad([](AttentionArgs& a) { a.lq = -1; });
    bad([](AttentionArgs& a) { a.q.data = nullptr; });
    bad([](AttentionArgs& a) { a.out = nullptr; });
    bad([](AttentionArgs& a) { a.n_groups = 2; });
    static const int32_t neg[2] = {0, -1};
    bad([](AttentionArgs& a) { a.groups = neg; a.n_groups = 1; });
    static const int32_t ok[2] = {1, 0};
    bad([](AttentionArgs& a) { a.groups = ok; a.n_groups = 0; });
    AttentionArgs empty = B.a;
    empty.lq = 0;
    CHECK_NOTHROW(attention(empty));
}

// ---- fast exp ----------------------------------------------------------------------------

namespace {

using ExpFn = void (*)(const float*, float*, int64_t);
struct ExpPath {
    const char* name;
    Isa isa;
    ExpFn exp, exp2;
    bool denormals;  // exact below FLT_MIN (else flushed to zero)
};

std::vector<ExpPath> exp_paths() {
    std::vector<ExpPath> v;
#if defined(DD_ARCH_X86)
    v.push_back({"avx2", Isa::Avx2, vexp::exp_avx2, vexp::exp2_avx2, false});
    v.push_back({"avx512", Isa::Avx512, vexp::exp_avx512, vexp::exp2_avx512, true});
#endif
#if defined(DD_ARCH_ARM64)
    v.push_back({"neon", Isa::Neon, vexp::exp_neon, vexp::exp2_neon, false});
#endif
    std::vector<ExpPath> ok;
    for (const ExpPath& p : v)
        if (isa_supported(p.isa)) ok.push_back(p);
    return ok;
}

struct ExpStats {
    double max_ulp = 0;      // over results >= FLT_MIN
    double max_tiny = 0;     // max |error| below FLT_MIN
};

// Error of fn over n points spread evenly on [lo, hi], against ref in double.
ExpStats measure(ExpFn fn, double (*ref)(double), float lo, float hi, int64_t n) {
    std::vector<float> x(static_cast<size_t>(n)), y(x.size());
    for (int64_t i = 0; i < n; ++i)
        x[size_t(i)] = float(lo + (double(hi) - lo) * double(i) / double(n - 1));
    fn(x.data(), y.data(), n);
    ExpStats s;
    for (int64_t i = 0; i < n; ++i) {
        const double r = ref(double(x[size_t(i)]));
        const double e = std::fabs(double(y[size_t(i)]) - r);
        if (r >= double(FLT_MIN)) {
            const int ex = std::ilogb(r);  // ulp of a float near r is 2^(ex - 23)
            s.max_ulp = std::max(s.max_ulp, e / std::ldexp(1.0, ex - 23));
        } else {
            s.max_tiny = std::max(s.max_tiny, e);
        }
    }
    return s;
}

double ref_exp(double x) { return std::exp(x); }
double ref_exp2(double x) { return std::exp2(x); }

} // namespace

TEST_CASE("fast exp approximations stay within 2 ulp (measured max ~1.6)") {
    for (const ExpPath& p : exp_paths()) {
        INFO(std::string(p.name));
        // 4M + 3 points: not a multiple of any vector width, so the tails are covered too.
        const ExpStats e = measure(p.exp, ref_exp, -88.0f, 88.0f, 4000003);
        const ExpStats e2 = measure(p.exp2, ref_exp2, -127.0f, 127.0f, 4000003);
        const ExpStats near0 = measure(p.exp, ref_exp, -1.0f, 1.0f, 1000001);
        INFO("exp ulp ", e.max_ulp, " exp2 ulp ", e2.max_ulp, " near 0 ulp ", near0.max_ulp);
        CHECK(e.max_ulp <= 2.0);
        CHECK(e2.max_ulp <= 2.0);
        CHECK(near0.max_ulp <= 2.0);
        // Below the normal range: exact denormals, or flushed to zero (error < FLT_MIN).
        const double tiny_tol =
            p.denormals ? 2.0 * std::numeric_limits<float>::denorm_min() : FLT_MIN;
        CHECK(e.max_tiny <= tiny_tol);
        CHECK(e2.max_tiny <= tiny_tol);

        const float inf = std::numeric_limits<float>::infinity();
        const float special[] = {0.0f, -0.0f, inf, -inf, std::nanf(""), 100.0f, -110.0f, 89.0f};
        float y[8], y2[8];
        p.exp(special, y, 8);
        p.exp2(special, y2, 8);
        CHECK(y[0] == 1.0f);
        CHECK(y[1] == 1.0f);
        CHECK(y[2] == inf);
        CHECK(y[3] == 0.0f);
        CHECK(std::isnan(y[4]));
        CHECK(y[5] == inf);
        CHECK(y[6] == 0.0f);
        CHECK(y[7] == inf);
        CHECK(y2[0] == 1.0f);
        CHECK(y2[2] == inf);
        CHECK(y2[3] == 0.0f);
        CHECK(std::isnan(y2[4]));
        CHECK(y2[5] == std::ldexp(1.0f, 100));  // exact
    }
}
