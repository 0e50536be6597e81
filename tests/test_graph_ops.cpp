// Every graph op run through the CPU backend against a naive double-precision reference,
// including strided views, broadcasting and the planner's memory reuse.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <sstream>

#include "tensor/backend.h"
#include "tensor/error.h"
#include "tensor/ops.h"
#include "tensor/planner.h"
#include "kernel_test_util.h"
#include "tensor/cpu/kernels.h"
#include "test_util.h"

using namespace dd;
using ddtest::max_rel_error;
using ddtest::random_floats;

namespace {

Tensor* filled(Graph& g, int64_t n0, int64_t n1, int64_t n2, int64_t n3, uint32_t seed, const char* name,
               float lo = -1, float hi = 1) {
    Tensor* t = g.input(DType::F32, n0, n1, n2, n3, name);
    auto v = random_floats(size_t(t->nelements()), seed, lo, hi);
    std::memcpy(t->data, v.data(), v.size() * sizeof(float));
    return t;
}

// Element (i0..i3) of a contiguous leaf.
double el(const Tensor* t, int64_t i0, int64_t i1 = 0, int64_t i2 = 0, int64_t i3 = 0) {
    return t->f32()[((i3 * t->ne[2] + i2) * t->ne[1] + i1) * t->ne[0] + i0];
}

// Runs g for `out`; the backend (which owns the activations) stays alive in `keep` if given.
std::vector<float> run(Graph& g, Tensor* out, size_t* peak = nullptr, size_t* naive = nullptr,
                       std::unique_ptr<Backend>* keep = nullptr) {
    g.output(out);
    auto be = make_backend("cpu", 2);
    be->compute(g);
    std::vector<float> r(size_t(out->nelements()));
    be->read(out, r.data());
    if (peak) *peak = be->peak_bytes();
    if (naive) *naive = be->naive_bytes();
    if (keep) *keep = std::move(be);
    return r;
}

template <class F>
std::vector<double> ref4(const int64_t ne[4], F f) {
    std::vector<double> r;
    for (int64_t i3 = 0; i3 < ne[3]; ++i3)
        for (int64_t i2 = 0; i2 < ne[2]; ++i2)
            for (int64_t i1 = 0; i1 < ne[1]; ++i1)
                for (int64_t i0 = 0; i0 < ne[0]; ++i0) r.push_back(f(i0, i1, i2, i3));
    return r;
}

} // namespace

TEST_CASE("permute + cont reorders elements") {
    Graph g;
    Tensor* x = filled(g, 3, 4, 5, 2, 1, "x");
    Tensor* y = cont(permute(x, 2, 0, 1, 3));  // x dim0 -> y dim2, dim1 -> 0, dim2 -> 1
    CHECK(y->ne[0] == 4);
    CHECK(y->ne[1] == 5);
    CHECK(y->ne[2] == 3);
    auto out = run(g, y);
    auto ref = ref4(y->ne, [&](int64_t a, int64_t b, int64_t c, int64_t d) { return el(x, c, a, b, d); });
    CHECK(max_rel_error(out, ref) == 0.0);
}

TEST_CASE("concat along every dimension, with a strided operand") {
    for (int dim = 0; dim < 4; ++dim) {
        Graph g;
        int64_t na[4] = {3, 2, 4, 2}, nb[4] = {3, 2, 4, 2};
        nb[dim] = 5;
        Tensor* a = filled(g, na[0], na[1], na[2], na[3], 2, "a");
        Tensor* bfull = filled(g, nb[0] + 1, nb[1], nb[2], nb[3], 3, "b");
        Tensor* b = slice(bfull, 0, 1, nb[0] + 1);  // non-contiguous rows
        Tensor* y = concat(a, b, dim);
        auto out = run(g, y);
        auto ref = ref4(y->ne, [&](int64_t i0, int64_t i1, int64_t i2, int64_t i3) {
            int64_t idx[4] = {i0, i1, i2, i3};
            if (idx[dim] < na[dim]) return el(a, i0, i1, i2, i3);
            idx[dim] -= na[dim];
            return el(bfull, idx[0] + 1, idx[1], idx[2], idx[3]);
        });
        CHECK(max_rel_error(out, ref) == 0.0);
    }
}

TEST_CASE("layer_norm with and without affine on a strided view") {
    Graph g;
    Tensor* x = filled(g, 40, 7, 3, 1, 4, "x", -3, 5);
    Tensor* w = filled(g, 24, 1, 1, 1, 5, "w");
    Tensor* b = filled(g, 24, 1, 1, 1, 6, "b");
    Tensor* xs = slice(x, 0, 10, 34);
    Tensor* y = layer_norm(xs, w, b, 1e-5f);
    Tensor* y2 = layer_norm(xs, nullptr, nullptr, 1e-6f);
    g.output(y2);
    auto out = run(g, y);
    auto ref = ref4(y->ne, [&](int64_t i0, int64_t i1, int64_t i2, int64_t i3) {
        double m = 0, v = 0;
        for (int k = 0; k < 24; ++k) m += el(x, 10 + k, i1, i2, i3);
        m /= 24;
        for (int k = 0; k < 24; ++k) v += std::pow(el(x, 10 + k, i1, i2, i3) - m, 2);
        v /= 24;
        return (el(x, 10 + i0, i1, i2, i3) - m) / std::sqrt(v + 1e-5) * el(w, i0) + el(b, i0);
    });
    CHECK(max_rel_error(out, ref) < 1e-6);
}

TEST_CASE("rope2d rotates pairs (j, j+D/4) of each half by row and column positions") {
    Graph g;
    const int64_t D = 12, H = 2, L = 5, B = 2;
    Tensor* x = filled(g, D, H, L, B, 7, "x");
    std::vector<int32_t> pos = {0, 0, 1, 1, 1, 2, 3, 1, 20, 36};
    Tensor* y = rope2d(x, g.own_table(pos), 100.0f);
    auto out = run(g, y);
    auto ref = ref4(y->ne, [&](int64_t i0, int64_t i1, int64_t i2, int64_t i3) {
        const int64_t half = D / 2, q = D / 4, part = i0 / half, j = (i0 % half) % q;
        const bool second = (i0 % half) >= q;
        const double ang = pos[size_t(2 * i2 + part)] * std::pow(100.0, -2.0 * double(j) / double(half));
        const int64_t base = part * half;
        const double a = el(x, base + j, i1, i2, i3), b = el(x, base + j + q, i1, i2, i3);
        return second ? b * std::cos(ang) + a * std::sin(ang) : a * std::cos(ang) - b * std::sin(ang);
    });
    CHECK(max_rel_error(out, ref) < 2e-6);
}

TEST_CASE("unary ops on every SIMD path, strided and contiguous, with vector tails") {
    struct Case { UnaryOp op; double (*f)(double); };
    const Case cases[] = {
        {UnaryOp::Gelu, [](double v) { return 0.5 * v * (1 + std::erf(v / std::sqrt(2.0))); }},
        {UnaryOp::Relu, [](double v) { return v > 0 ? v : 0.0; }},
        {UnaryOp::Silu, [](double v) { return v / (1 + std::exp(-v)); }},
        {UnaryOp::Exp, [](double v) { return std::exp(v); }},
        {UnaryOp::ExpP1, [](double v) { return std::exp(v) + 1; }},
        {UnaryOp::Sigmoid, [](double v) { return 1 / (1 + std::exp(-v)); }},
    };
    kt::CpuStateGuard guard;
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        for (const Case& c : cases)
            for (bool strided : {true, false}) {
                Graph g;
                Tensor* x = filled(g, 33, 5, 1, 1, 8, "x", -6, 6);
                Tensor* y = unary(strided ? permute(x, 1, 0, 2, 3) : x, c.op);
                auto out = run(g, y);
                auto ref = ref4(y->ne, [&](int64_t i0, int64_t i1, int64_t, int64_t) {
                    return c.f(strided ? el(x, i1, i0) : el(x, i0, i1));
                });
                CHECK_MESSAGE(max_rel_error(out, ref) < 1e-6, "op " << int(c.op) << " isa " << std::string(cpu::isa_name(isa)));
            }
    }
}

TEST_CASE("relu keeps NaN (as PyTorch does) on every SIMD path, in vectors and tails") {
    kt::CpuStateGuard guard;
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        Graph g;
        Tensor* x = filled(g, 37, 1, 1, 1, 3, "x", -1, 1);
        float* v = static_cast<float*>(x->data);
        for (int i : {0, 9, 35}) v[i] = NAN;
        auto out = run(g, unary(x, UnaryOp::Relu));
        for (int i = 0; i < 37; ++i) {
            INFO("isa " << cpu::isa_name(isa) << " element " << i);
            if (std::isnan(v[i])) CHECK(std::isnan(out[size_t(i)]));
            else CHECK(out[size_t(i)] == (v[i] > 0 ? v[i] : 0.0f));
        }
    }
}

TEST_CASE("binary ops broadcast b over a") {
    Graph g;
    Tensor* a = filled(g, 6, 4, 3, 2, 9, "a");
    Tensor* b = filled(g, 6, 1, 3, 1, 10, "b", 0.5f, 2.0f);
    Tensor* c = filled(g, 1, 4, 1, 2, 11, "c", 0.5f, 2.0f);
    Tensor* y = div(mul(sub(add(a, b), c), b), c);
    auto out = run(g, y);
    auto ref = ref4(y->ne, [&](int64_t i0, int64_t i1, int64_t i2, int64_t i3) {
        const double bb = el(b, i0, 0, i2, 0), cc = el(c, 0, i1, 0, i3);
        return (el(a, i0, i1, i2, i3) + bb - cc) * bb / cc;
    });
    CHECK(max_rel_error(out, ref) < 1e-6);
    Graph g2;
    Tensor* x = filled(g2, 4, 3, 1, 1, 1, "x");
    Tensor* z = filled(g2, 3, 3, 1, 1, 1, "z");
    CHECK_THROWS_WITH(add(x, z), "elementwise op: 'z' [3, 3, 1, 1] cannot be broadcast to 'x' [4, 3, 1, 1]");
}

TEST_CASE("affine and swiglu on every SIMD path, contiguous and strided") {
    kt::CpuStateGuard guard;
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        for (bool strided : {false, true}) {
            Graph g;
            Tensor* x = filled(g, 42, 5, 2, 1, 12, "x", -4, 4);  // halves of 21: a vector tail
            Tensor* a = affine(x, 0.5f, 0.25f);
            // Strided: the same values seen through a transposed copy (nb[0] != 4).
            Tensor* y = swiglu(strided ? permute(cont(permute(a, 1, 0, 2, 3)), 1, 0, 2, 3) : a);
            auto out = run(g, y);
            auto ref = ref4(y->ne, [&](int64_t i0, int64_t i1, int64_t i2, int64_t) {
                const double gt = el(x, i0, i1, i2) * 0.5 + 0.25, up = el(x, i0 + 21, i1, i2) * 0.5 + 0.25;
                return gt / (1 + std::exp(-gt)) * up;
            });
            CHECK_MESSAGE(max_rel_error(out, ref) < 1e-6, "isa " << std::string(cpu::isa_name(isa)) << " strided " << strided);
        }
    }
}

namespace {
// PyTorch's coordinate maps, in double.
double bilinear_ref(const Tensor* x, int64_t c, int64_t n, double sy, double sx) {
    const int64_t iw = x->ne[0], ih = x->ne[1];
    const int64_t y0 = std::min<int64_t>(int64_t(std::floor(sy)), ih - 1), x0 = std::min<int64_t>(int64_t(std::floor(sx)), iw - 1);
    const int64_t y1 = std::min(y0 + 1, ih - 1), x1 = std::min(x0 + 1, iw - 1);
    const double ly = sy - double(y0), lx = sx - double(x0);
    return (1 - ly) * ((1 - lx) * el(x, x0, y0, c, n) + lx * el(x, x1, y0, c, n)) +
           ly * ((1 - lx) * el(x, x0, y1, c, n) + lx * el(x, x1, y1, c, n));
}
double keys(double t) {
    const double A = -0.75, a = std::fabs(t);
    if (a <= 1) return (A + 2) * a * a * a - (A + 3) * a * a + 1;
    if (a < 2) return A * a * a * a - 5 * A * a * a + 8 * A * a - 4 * A;
    return 0;
}
} // namespace

TEST_CASE("bilinear resize, both align_corners conventions, up and down") {
    for (bool ac : {false, true}) {
        for (auto [ow, oh] : {std::pair<int64_t, int64_t>{17, 9}, {3, 2}, {1, 1}, {40, 23}}) {
            Graph g;
            Tensor* x = filled(g, 7, 5, 3, 2, 13, "x");
            Tensor* y = resize_bilinear(x, ow, oh, ac);
            auto out = run(g, y);
            auto ref = ref4(y->ne, [&](int64_t i0, int64_t i1, int64_t c, int64_t n) {
                double sx, sy;
                if (ac) {
                    sx = ow > 1 ? double(i0) * 6.0 / double(ow - 1) : 0;
                    sy = oh > 1 ? double(i1) * 4.0 / double(oh - 1) : 0;
                } else {
                    sx = std::max(0.0, (double(i0) + 0.5) * 7.0 / double(ow) - 0.5);
                    sy = std::max(0.0, (double(i1) + 0.5) * 5.0 / double(oh) - 0.5);
                }
                return bilinear_ref(x, c, n, sy, sx);
            });
            CHECK(max_rel_error(out, ref) < 1e-6);
        }
    }
}

TEST_CASE("bicubic resize uses the scale-factor coordinate map (pos-embed resampling)") {
    Graph g;
    Tensor* x = filled(g, 37, 37, 4, 1, 14, "x");
    const double sy = (20 + 0.1) / 37, sx = (36 + 0.1) / 37;
    Tensor* y = resize_bicubic_scale(x, 36, 20, sx, sy);
    auto out = run(g, y);
    auto ref = ref4(y->ne, [&](int64_t i0, int64_t i1, int64_t c, int64_t) {
        const double srcx = (double(i0) + 0.5) / sx - 0.5, srcy = (double(i1) + 0.5) / sy - 0.5;
        const int64_t fx = int64_t(std::floor(srcx)), fy = int64_t(std::floor(srcy));
        double acc = 0;
        for (int a = -1; a <= 2; ++a)
            for (int b = -1; b <= 2; ++b) {
                const int64_t yy = std::clamp<int64_t>(fy + a, 0, 36), xx = std::clamp<int64_t>(fx + b, 0, 36);
                acc += keys(srcy - double(fy + a)) * keys(srcx - double(fx + b)) * el(x, xx, yy, c);
            }
        return acc;
    });
    CHECK(max_rel_error(out, ref) < 1e-5);
}

TEST_CASE("linear through the graph: strided input is made row-uniform, bias added") {
    Graph g;
    Tensor* x = filled(g, 10, 6, 3, 1, 15, "x");
    Tensor* w = filled(g, 8, 5, 1, 1, 16, "w");
    Tensor* b = filled(g, 5, 1, 1, 1, 17, "b");
    Tensor* xs = slice(x, 0, 2, 10);
    Tensor* y = linear(xs, w, b);
    auto out = run(g, y);
    auto ref = ref4(y->ne, [&](int64_t n, int64_t i1, int64_t i2, int64_t) {
        double acc = el(b, n);
        for (int k = 0; k < 8; ++k) acc += el(x, 2 + k, i1, i2) * el(w, k, n);
        return acc;
    });
    CHECK(max_rel_error(out, ref) < 1e-6);
    CHECK_THROWS_WITH(linear(x, w, b), "linear: input 'x' [10, 6, 3, 1] has 10 features, weight 'w' [8, 5, 1, 1] expects 8");
}

TEST_CASE("the cpu:bf16 backend runs linear layers on bf16-rounded operands, only during its compute") {
    Graph g;
    Tensor* x = filled(g, 40, 12, 1, 1, 31, "x");
    Tensor* w = filled(g, 40, 24, 1, 1, 32, "w");
    Tensor* y = linear(x, w, nullptr);
    g.output(y);
    auto be = make_backend("cpu:bf16", 2);
    CHECK(be->name() == "cpu:bf16");
    be->compute(g);
    CHECK(cpu::matmul_precision() == cpu::MatmulPrecision::F32);  // restored on this thread
    std::vector<float> out(size_t(y->nelements()));
    be->read(y, out.data());
    auto ref = ref4(y->ne, [&](int64_t n, int64_t m, int64_t, int64_t) {
        double acc = 0;
        for (int k = 0; k < 40; ++k) acc += double(bf16_round(float(el(x, k, m)))) * bf16_round(float(el(w, k, n)));
        return acc;
    });
    CHECK(max_rel_error(out, ref) < 1e-6);
}

TEST_CASE("attention on head views of a fused qkv tensor, plain and grouped") {
    const int64_t D = 8, H = 2, L = 5, B = 3;
    Graph g;
    Tensor* qkv = filled(g, 3 * D * H, L, B, 1, 18, "qkv", -2, 2);
    auto head_view = [&](int part) {
        const int64_t ne[4] = {D, H, L, B};
        const size_t nb[4] = {4, size_t(D) * 4, qkv->nb[1], qkv->nb[2]};
        return view(qkv, ne, nb, size_t(part * D * H) * 4);
    };
    Tensor* q = head_view(0);
    Tensor* k = head_view(1);
    Tensor* v = head_view(2);
    // Query batch b attends to kv batches groups[b][0..1] concatenated.
    const int32_t* groups = g.own_table({0, 2, 1, 1, 2, 0});
    Tensor* plain = attention(q, k, v, 0.35f);
    Tensor* grouped = attention(q, k, v, 0.35f, groups, 2);
    g.output(plain);
    std::unique_ptr<Backend> be;
    auto out_g = run(g, grouped, nullptr, nullptr, &be);
    auto qkv_at = [&](int part, int64_t d, int64_t h, int64_t l, int64_t bb) {
        return el(qkv, part * D * H + h * D + d, l, bb);
    };
    auto ref_for = [&](std::vector<int32_t> kvb) {
        return [=](int64_t d, int64_t h, int64_t l, int64_t bb) {
            std::vector<double> s;
            std::vector<std::pair<int64_t, int64_t>> keys;
            for (int gi = 0; gi < int(kvb.size() / B); ++gi)
                for (int64_t j = 0; j < L; ++j) keys.push_back({kvb[size_t(bb) * (kvb.size() / B) + gi], j});
            double mx = -1e300;
            for (auto [kb, j] : keys) {
                double acc = 0;
                for (int64_t e = 0; e < D; ++e) acc += qkv_at(0, e, h, l, bb) * qkv_at(1, e, h, j, kb);
                s.push_back(acc * 0.35);
                mx = std::max(mx, s.back());
            }
            double den = 0, num = 0;
            for (size_t i = 0; i < s.size(); ++i) {
                const double p = std::exp(s[i] - mx);
                den += p;
                num += p * qkv_at(2, d, h, keys[i].second, keys[i].first);
            }
            return num / den;
        };
    };
    CHECK(max_rel_error(out_g, ref4(grouped->ne, ref_for({0, 2, 1, 1, 2, 0}))) < 1e-5);
    std::vector<float> out_p(size_t(plain->nelements()));
    be->read(plain, out_p.data());
    CHECK(max_rel_error(out_p, ref4(plain->ne, ref_for({0, 1, 2}))) < 1e-5);
}

TEST_CASE("conv2d and conv_transpose2d through the graph") {
    Graph g;
    Tensor* x = filled(g, 9, 7, 3, 2, 19, "x");
    Tensor* w = filled(g, 3, 3, 3, 4, 20, "w");
    Tensor* b = filled(g, 4, 1, 1, 1, 21, "b");
    Tensor* y = conv2d(x, w, b, 2, 1);
    Tensor* wt = filled(g, 4, 2, 2, 3, 22, "wt");  // (Cin, k, k, Cout)
    Tensor* z = conv_transpose2d(y, wt, nullptr, 2);
    g.output(y);
    std::unique_ptr<Backend> be;
    auto out_z = run(g, z, nullptr, nullptr, &be);
    auto ref_y = ref4(y->ne, [&](int64_t ox, int64_t oy, int64_t co, int64_t n) {
        double acc = el(b, co);
        for (int64_t ci = 0; ci < 3; ++ci)
            for (int64_t a = 0; a < 3; ++a)
                for (int64_t c = 0; c < 3; ++c) {
                    const int64_t iy = oy * 2 - 1 + a, ix = ox * 2 - 1 + c;
                    if (iy >= 0 && iy < 7 && ix >= 0 && ix < 9) acc += el(x, ix, iy, ci, n) * el(w, c, a, ci, co);
                }
        return acc;
    });
    std::vector<float> out_y(size_t(y->nelements()));
    be->read(y, out_y.data());
    CHECK(max_rel_error(out_y, ref_y) < 1e-5);
    auto ref_z = ref4(z->ne, [&](int64_t ox, int64_t oy, int64_t co, int64_t n) {
        double acc = 0;
        for (int64_t ci = 0; ci < 4; ++ci)
            acc += double(out_y[size_t(((n * 4 + ci) * y->ne[1] + oy / 2) * y->ne[0] + ox / 2)]) * el(wt, ci, ox % 2, oy % 2, co);
        return acc;
    });
    CHECK(max_rel_error(out_z, ref_z) < 1e-5);
}

namespace {

// Linear -> GELU -> LayerScale -> residual, conv -> ReLU, and an RCU with two residual adds,
// next to chains that must not fuse: a product read twice, an operand computed after the
// producer, a product that is itself an output. barrier marks every intermediate an output,
// which stops all fusion: the two runs must agree bit for bit.
struct FusionGraph {
    Graph g;
    std::vector<Tensor*> results;
    explicit FusionGraph(bool barrier) {
        auto out = [&](Tensor* t) { if (barrier) g.output(t); return t; };
        Tensor* x = filled(g, 24, 10, 1, 1, 40, "x");
        Tensor* w1 = filled(g, 24, 40, 1, 1, 41, "w1", -0.3f, 0.3f);
        Tensor* b1 = filled(g, 40, 1, 1, 1, 42, "b1");
        Tensor* w2 = filled(g, 40, 24, 1, 1, 43, "w2", -0.3f, 0.3f);
        Tensor* ls = filled(g, 24, 1, 1, 1, 44, "ls");
        Tensor* h = out(gelu(out(linear(x, w1, b1))));
        results.push_back(add(x, mul(out(linear(h, w2, nullptr)), ls)));          // fuses 3 steps
        Tensor* y = linear(x, w1, nullptr);
        results.push_back(add(relu(y), y));                                        // y read twice
        results.push_back(add(out(linear(x, w1, b1)), affine(linear(x, w1, nullptr), 2, 1)));  // partner later
        Tensor* z = linear(x, w1, b1);
        g.output(z);
        results.push_back(relu(z));                                                // z is an output

        Tensor* m = filled(g, 13, 9, 4, 2, 45, "map");
        Tensor* c1 = filled(g, 3, 3, 4, 4, 46, "c1", -0.3f, 0.3f);
        Tensor* c2 = filled(g, 3, 3, 4, 4, 47, "c2", -0.3f, 0.3f);
        Tensor* cb = filled(g, 4, 1, 1, 1, 48, "cb");
        Tensor* prev = filled(g, 13, 9, 4, 2, 49, "prev");
        Tensor* r = out(relu(out(conv2d(relu(m), c1, cb, 1, 1))));
        results.push_back(add(prev, out(add(m, out(conv2d(r, c2, cb, 1, 1))))));  // RCU + skip
        for (Tensor* t : results) g.output(t);
    }
};

} // namespace

TEST_CASE("fused epilogues give the unfused results bit for bit, and only where allowed") {
    kt::CpuStateGuard guard;
    for (cpu::Isa isa : kt::available_isas()) {
        cpu::set_isa(isa);
        std::vector<std::vector<float>> got[2];
        std::vector<OpStats> stats[2];
        for (int barrier = 0; barrier < 2; ++barrier) {
            FusionGraph fg(barrier == 1);
            auto be = make_backend("cpu", 2);
            ComputeOptions opt;
            opt.profile = true;
            be->compute(fg.g, opt);
            stats[barrier] = be->stats();
            for (Tensor* t : fg.results) {
                got[barrier].emplace_back(size_t(t->nelements()));
                be->read(t, got[barrier].back().data());
            }
        }
        for (size_t i = 0; i < got[0].size(); ++i)
            CHECK_MESSAGE(got[0][i] == got[1][i], "result " << i << " isa " << std::string(cpu::isa_name(isa)));
        auto count = [](const std::vector<OpStats>& v, Op op) {
            for (const OpStats& s : v)
                if (s.op == op) return s.count;
            return 0;
        };
        // Unfused: GELU and 4 ReLUs; mul and 5 adds.
        CHECK(count(stats[1], Op::Unary) == 5);
        CHECK(count(stats[1], Op::Binary) == 6);
        // Fused away: GELU, conv1's ReLU, the LayerScale mul, its residual add and the RCU's two
        // adds. Left: relu(y), relu(z), relu(m) (of an input), add(relu(y), y), add(_, affine).
        CHECK(count(stats[0], Op::Unary) == 3);
        CHECK(count(stats[0], Op::Binary) == 2);
    }
}

TEST_CASE("planner: a ViT-like chain reuses memory and still computes the right thing") {
    Graph g;
    const int64_t C = 32, L = 50;
    Tensor* x = filled(g, C, L, 1, 1, 23, "x");
    Tensor* w1 = filled(g, C, 4 * C, 1, 1, 24, "w1", -0.2f, 0.2f);
    Tensor* w2 = filled(g, 2 * C, C, 1, 1, 25, "w2", -0.2f, 0.2f);
    Tensor* h = x;
    const int blocks = 12;
    for (int i = 0; i < blocks; ++i) {
        Tensor* n = layer_norm(h, nullptr, nullptr, 1e-6f);
        h = add(h, linear(swiglu(linear(n, w1, nullptr)), w2, nullptr));
    }
    size_t peak = 0, naive = 0;
    auto out = run(g, h, &peak, &naive);
    // Reference: the same blocks in double.
    std::vector<double> cur(size_t(C * L));
    for (size_t i = 0; i < cur.size(); ++i) cur[i] = x->f32()[i];
    for (int i = 0; i < blocks; ++i) {
        std::vector<double> next = cur;
        for (int64_t l = 0; l < L; ++l) {
            double m = 0, v = 0;
            for (int64_t c = 0; c < C; ++c) m += cur[size_t(l * C + c)];
            m /= C;
            for (int64_t c = 0; c < C; ++c) v += std::pow(cur[size_t(l * C + c)] - m, 2);
            v /= C;
            std::vector<double> nrm(static_cast<size_t>(C)), up(static_cast<size_t>(4 * C)), act(static_cast<size_t>(2 * C));
            for (int64_t c = 0; c < C; ++c) nrm[size_t(c)] = (cur[size_t(l * C + c)] - m) / std::sqrt(v + 1e-6);
            for (int64_t o = 0; o < 4 * C; ++o) {
                double acc = 0;
                for (int64_t c = 0; c < C; ++c) acc += nrm[size_t(c)] * el(w1, c, o);
                up[size_t(o)] = acc;
            }
            for (int64_t o = 0; o < 2 * C; ++o) {
                const double gt = up[size_t(o)];
                act[size_t(o)] = gt / (1 + std::exp(-gt)) * up[size_t(o + 2 * C)];
            }
            for (int64_t o = 0; o < C; ++o) {
                double acc = 0;
                for (int64_t c = 0; c < 2 * C; ++c) acc += act[size_t(c)] * el(w2, c, o);
                next[size_t(l * C + o)] += acc;
            }
        }
        cur = next;
    }
    CHECK(max_rel_error(out, cur) < 1e-5);
    MESSAGE("peak " << peak << " bytes, without reuse " << naive);
    CHECK(peak * 8 < naive);
    CHECK(peak >= size_t(4 * C * L * 4));  // at least the widest live tensor
}

TEST_CASE("the CPU peak: measured clock, physical cores (hyper-threads share one core's FMA pipes)") {
    // Two sockets of two cores, each core with two hyper-threads: 8 processors, 4 cores.
    std::string ht;
    for (int p = 0; p < 8; ++p)
        ht += "processor\t: " + std::to_string(p) + "\nphysical id\t: " + std::to_string(p / 4) +
              "\ncore id\t\t: " + std::to_string((p / 2) % 2) + "\nflags\t\t: fma\n\n";
    std::istringstream a(ht);
    CHECK(cpu::count_physical_cores(a) == 4);
    // Only the CPUs the process may run on count: two hyper-threads of one core are one core.
    std::istringstream siblings(ht), spread(ht);
    CHECK(cpu::count_physical_cores(siblings, [](long p) { return p == 0 || p == 1; }) == 1);
    CHECK(cpu::count_physical_cores(spread, [](long p) { return p == 0 || p == 2 || p == 5; }) == 3);
    // No topology fields (some ARM and virtual machines): every processor counts.
    std::istringstream b("processor\t: 0\nBogoMIPS\t: 50\n\nprocessor\t: 1\nBogoMIPS\t: 50\n\nprocessor\t: 2\n");
    CHECK(cpu::count_physical_cores(b) == 3);
    std::istringstream c("");
    CHECK(cpu::count_physical_cores(c) == 0);
    // The clock is measured where the add-chain probe exists (a broken probe reads 0 or absurd).
#if defined(__x86_64__) || defined(__aarch64__)
    CHECK(cpu::measured_mhz() > 200);
    CHECK(cpu::measured_mhz() < 8000);
    CHECK(cpu::clock_mhz() == cpu::measured_mhz());
#endif
    // The backend's peak uses at most that many cores.
    CHECK(cpu::peak_cores(1) == 1);
    CHECK(cpu::peak_cores(4096) == cpu::physical_cores());
    auto be = make_backend("cpu", 2 * cpu::physical_cores());
    CHECK(be->peak_flops() == doctest::Approx(1e9 * cpu::physical_cores() * cpu::peak_gflops_per_core(cpu::active_isa())));
}

TEST_CASE("a profiled compute times every node once, in run order; an unprofiled one none") {
    Graph g;
    Tensor* x = filled(g, 8, 8, 1, 1, 26, "x");
    Tensor* a = relu(x);
    Tensor* b = exp(reshape(a, 64));  // the reshape is a view: no time of its own
    Tensor* c = relu(b);
    g.output(c);
    auto be = make_backend("cpu", 1);
    ComputeOptions opt;
    opt.profile = true;
    be->compute(g, opt);
    const std::vector<NodeTime>& times = be->node_times();
    REQUIRE(times.size() == 3);
    CHECK(times[0].node == a);
    CHECK(times[1].node == b);
    CHECK(times[2].node == c);
    for (const NodeTime& t : times) CHECK(t.seconds >= 0);
    be->compute(g);
    CHECK(be->node_times().empty());
}

TEST_CASE("progress callback sees every node and can cancel") {
    Graph g;
    Tensor* x = filled(g, 8, 8, 1, 1, 26, "x");
    Tensor* y = relu(exp(relu(x)));
    g.output(y);
    auto be = make_backend("cpu", 1);
    int calls = 0, last_total = 0;
    ComputeOptions opt;
    opt.progress = [&](int done, int total, int) { calls = done; last_total = total; return true; };
    be->compute(g, opt);
    CHECK(calls == 3);
    CHECK(last_total == 3);
    opt.progress = [](int done, int, int) { return done < 2; };
    CHECK_THROWS_WITH(be->compute(g, opt), "cancelled");
#ifdef DD_WITH_CUDA
    CHECK_THROWS_WITH(make_backend("tpu"), "unknown backend 'tpu' (available: cpu, cpu:bf16, cuda, cuda:bf16, cuda:f16)");
#else
    CHECK_THROWS_WITH(make_backend("tpu"), "unknown backend 'tpu' (available: cpu, cpu:bf16)");
#endif
}
