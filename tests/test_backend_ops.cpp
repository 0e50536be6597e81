// Every graph op on the CUDA backend against the CPU backend, ggml test-backend-ops style:
// random shapes, strided views, broadcasting, every weight DType for the GEMM ops, the grouped
// attention table, and the 16-bit precisions. Without a CUDA device (or a build without
// DD_CUDA) the cases print "skipped" and pass, so the file is compiled and run everywhere.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "kernel_test_util.h"
#include "tensor/backend.h"
#include "tensor/error.h"
#include "tensor/ops.h"
#include "tensor/quant.h"
#ifdef DD_WITH_CUDA
#include "tensor/cuda/cuda_backend.h"
#endif
#include "test_util.h"

using namespace dd;

namespace {

// The CUDA backend dequantizes block weights; its results are held to the CPU's dequantize-then-
// f32 path, not to the CPU int8 GEMM (whose activation rounding test_matmul_int8.cpp covers).
const struct ForceDequantPath {
    ForceDequantPath() { dd::cpu::set_weight_path(dd::cpu::WeightPath::Dequant); }
} kForceDequantPath;

// One backend per name for the whole run (weights stay cached between cases, as in real use);
// nullptr when this build or machine has no CUDA, with the reason in why().
Backend* device(const std::string& name = "cuda") {
    static std::map<std::string, std::unique_ptr<Backend>> made;
    static std::string reason;
    if (!reason.empty()) return nullptr;
    auto it = made.find(name);
    if (it != made.end()) return it->second.get();
    try {
        Backend* b = (made[name] = make_backend(name)).get();
#ifdef DD_WITH_CUDA
        // Graph replay is tested in every precision, also where it is off by default.
        if (auto* cb = dynamic_cast<cuda::CudaBackend*>(b)) cb->set_graphs(true);
#endif
        return b;
    } catch (const dd::Error& e) {
        reason = e.what();
        return nullptr;
    }
}
const std::string& why_no_device() {
    static std::string r;
    if (r.empty()) {
        try {
            make_backend("cuda");
        } catch (const dd::Error& e) {
            r = e.what();
        }
    }
    return r;
}

// Weight bytes live until the end of the run: the device caches weights by host address.
std::deque<std::vector<unsigned char>>& weight_store() {
    static std::deque<std::vector<unsigned char>> d;
    return d;
}

// A graph plus the bytes its external (weight) leaves point into.
struct Case {
    Graph g;
    std::deque<std::vector<unsigned char>>& bytes = weight_store();
    uint32_t seed = 1;

    Tensor* input(int64_t n0, int64_t n1 = 1, int64_t n2 = 1, int64_t n3 = 1, float lo = -1, float hi = 1) {
        Tensor* t = g.input(DType::F32, n0, n1, n2, n3, "in" + std::to_string(seed));
        auto v = ddtest::random_floats(size_t(t->nelements()), seed++, lo, hi);
        std::memcpy(t->data, v.data(), v.size() * sizeof(float));
        return t;
    }
    // A weight leaf of `type`, ne = {n0, n1, n2, n3}, as the model loader makes them.
    Tensor* weight(DType type, int64_t n0, int64_t n1, int64_t n2 = 1, int64_t n3 = 1) {
        std::mt19937 rng(seed++);
        const int64_t rows = n1 * n2 * n3;
        kt::Weights w = kt::make_weights(rng, type, rows, n0);
        bytes.push_back(std::move(w.bytes));
        const int64_t ne[4] = {n0, n1, n2, n3};
        return g.external(type, ne, bytes.back().data(), "w" + std::to_string(seed));
    }
    Tensor* bias(int64_t n) { return input(n); }
};

// max |dev − cpu| / max |cpu| over the tensor.
double rel_diff(const std::vector<float>& got, const std::vector<float>& ref) {
    double num = 0, den = 1e-30;
    for (size_t i = 0; i < ref.size(); ++i) {
        const double d = std::fabs(double(got[i]) - double(ref[i]));
        num = std::isnan(d) ? INFINITY : std::fmax(num, d);
        den = std::fmax(den, std::fabs(double(ref[i])));
    }
    return num / den;
}

std::vector<float> read_all(Backend& be, const Tensor* t) {
    std::vector<float> v(size_t(t->nelements()));
    be.read(t, v.data());
    return v;
}

// Runs the case's outputs on both backends; checks each output within tol.
void check(Case& c, const std::vector<Tensor*>& outs, double tol, const std::string& what,
           const std::string& backend = "cuda") {
    Backend* dev = device(backend);
    if (!dev) return;
    for (Tensor* t : outs) c.g.output(t);
    auto cpu = make_backend("cpu", 2);
    cpu->compute(c.g);
    dev->compute(c.g);
    for (size_t i = 0; i < outs.size(); ++i) {
        const double e = rel_diff(read_all(*dev, outs[i]), read_all(*cpu, outs[i]));
        CHECK_MESSAGE(e <= tol, what << " output " << i << " " << outs[i]->shape_str() << " on " << backend
                                     << ": rel diff " << e << " > " << tol);
    }
}

bool have_device() { return device() != nullptr; }

const char* name_of(DType t) { return dtype_name(t); }

} // namespace

TEST_CASE("cuda backend: availability") {
    if (!have_device()) {
        MESSAGE("skipped: no CUDA device (" << why_no_device() << ")");
        return;
    }
    MESSAGE("running on " << device()->name());
    CHECK_THROWS_AS(make_backend("cuda:f64"), dd::Error);
}

TEST_CASE("cuda backend: cont, views and strided reads") {
    if (!have_device()) return;
    Case c;
    Tensor* x = c.input(5, 4, 3, 2);
    Tensor* a = cont(permute(x, 2, 0, 1, 3));
    Tensor* b = cont(slice(x, 0, 1, 4));
    Tensor* small = c.input(5, 1, 3, 1);
    Tensor* e = cont(expand(small, 5, 4, 3, 2));
    Tensor* r = relu(x);
    Tensor* v = permute(r, 1, 0, 3, 2);  // a strided view of a computed node, read directly
    check(c, {a, b, e, v}, 0, "cont");
}

TEST_CASE("cuda backend: concat along every dimension, strided operand") {
    if (!have_device()) return;
    for (int dim = 0; dim < 4; ++dim) {
        Case c;
        int64_t nb[4] = {3, 2, 4, 2};
        nb[dim] = 5;
        Tensor* a = c.input(3, 2, 4, 2);
        Tensor* bfull = c.input(nb[0] + 1, nb[1], nb[2], nb[3]);
        Tensor* b = slice(bfull, 0, 1, nb[0] + 1);
        check(c, {concat(a, b, dim)}, 0, "concat dim " + std::to_string(dim));
    }
    // Rows longer than a warp (the kernel's lanes stride along dim 0) and a permuted a.
    for (int dim = 0; dim < 4; ++dim) {
        Case c;
        int64_t na[4] = {70, 3, 2, 2}, nb[4] = {70, 3, 2, 2};
        nb[dim] = dim == 0 ? 45 : 1;
        Tensor* a = permute(c.input(na[1], na[0], na[2], na[3]), 1, 0, 2, 3);
        Tensor* b = c.input(nb[0], nb[1], nb[2], nb[3]);
        check(c, {concat(a, b, dim), concat(b, a, dim)}, 0, "long-row concat dim " + std::to_string(dim));
    }
}

TEST_CASE("cuda backend: unary, affine, swiglu on strided inputs") {
    if (!have_device()) return;
    Case c;
    Tensor* x = permute(c.input(7, 6, 5, 2, -4, 4), 1, 2, 0, 3);
    std::vector<Tensor*> outs;
    for (UnaryOp op : {UnaryOp::Gelu, UnaryOp::Relu, UnaryOp::Silu, UnaryOp::Exp, UnaryOp::ExpP1, UnaryOp::Sigmoid})
        outs.push_back(unary(x, op));
    outs.push_back(affine(x, 1.7f, -0.3f));
    outs.push_back(swiglu(c.input(32, 9, 2)));
    outs.push_back(swiglu(slice(c.input(20, 9, 3), 1, 2, 7)));
    outs.push_back(swiglu(permute(c.input(6, 16, 3), 1, 0, 2, 3)));
    check(c, outs, 2e-6, "unary");
}

TEST_CASE("cuda backend: binary ops with broadcasting") {
    if (!have_device()) return;
    const int64_t ne[4] = {9, 5, 4, 3};
    const int64_t shapes[][4] = {{9, 5, 4, 3}, {1, 5, 4, 3}, {9, 1, 1, 1}, {1, 1, 1, 1}, {9, 1, 4, 1}, {1, 5, 1, 3}};
    for (BinaryOp op : {BinaryOp::Add, BinaryOp::Sub, BinaryOp::Mul, BinaryOp::Div}) {
        Case c;
        Tensor* a = c.input(ne[0], ne[1], ne[2], ne[3]);
        Tensor* at = permute(c.input(ne[1], ne[0], ne[2], ne[3]), 1, 0, 2, 3);  // strided a
        std::vector<Tensor*> outs;
        for (const auto& s : shapes) {
            Tensor* b = c.input(s[0], s[1], s[2], s[3], 0.5f, 2.0f);
            outs.push_back(binary(a, b, op));
            outs.push_back(binary(at, b, op));
        }
        check(c, outs, 0, "binary op " + std::to_string(int(op)));
    }
}

TEST_CASE("cuda backend: layer_norm") {
    if (!have_device()) return;
    for (int64_t n : {13, 64, 100, 200, 400, 1024, 1536, 2000}) {  // every register-row width, and the loop
        Case c;
        Tensor* x = c.input(n, 7, 3, 1, -2, 3);
        Tensor* rows = slice(c.input(n, 9, 2), 1, 1, 8);  // packed rows at a stride
        Tensor* w = c.input(n);
        Tensor* b = c.input(n);
        check(c, {layer_norm(x, w, b, 1e-6f), layer_norm(x, w, nullptr, 1e-5f), layer_norm(x, nullptr, nullptr, 1e-5f),
                  layer_norm(rows, w, b, 1e-5f)},
              2e-6, "layer_norm n " + std::to_string(n));
    }
}

TEST_CASE("cuda backend: rope2d") {
    if (!have_device()) return;
    for (int64_t D : {12, 64, 96}) {
        Case c;
        const int64_t H = 3, L = 17, B = 2;
        std::mt19937 rng(7);
        std::vector<int32_t> pos(size_t(2 * L));
        for (int64_t i = 0; i < L; ++i) {
            pos[size_t(2 * i)] = int32_t(rng() % 21);
            pos[size_t(2 * i + 1)] = int32_t(rng() % 37);
        }
        const int32_t* table = c.g.own_table(pos);
        Tensor* fused = c.input(3 * D * H, L, B, 1, -2, 2);
        const int64_t ne[4] = {D, H, L, B};
        const size_t nb[4] = {4, size_t(D) * 4, size_t(3 * D * H) * 4, size_t(3 * D * H * L) * 4};
        Tensor* k = view(fused, ne, nb, size_t(D * H) * 4);
        check(c, {rope2d(k, table, 100.0f), rope2d(c.input(D, H, L, B), table, 10000.0f)}, 2e-6,
              "rope2d D " + std::to_string(D));
    }
}

TEST_CASE("cuda backend: linear, every weight type") {
    if (!have_device()) return;
    struct Shape { int64_t m, k, n; bool bias, strided; };
    const Shape shapes[] = {{1, 64, 48, true, false}, {37, 96, 130, false, false}, {300, 256, 64, true, true},
                            {70, 512, 40, true, false}};
    for (DType type : kt::all_weight_types())
        for (const Shape& s : shapes) {
            if (s.k % kt::block_of(type)) continue;  // K-quant rows are 256 long
            Case c;
            Tensor* x = s.strided ? slice(c.input(s.k + 32, s.m), 0, 16, 16 + s.k) : c.input(s.k, s.m);
            Tensor* w = c.weight(type, s.k, s.n);
            Tensor* y = linear(x, w, s.bias ? c.bias(s.n) : nullptr);
            Tensor* y3 = linear(c.input(s.k, 7, 3), w, nullptr);
            check(c, {y, y3}, 1e-5,
                  std::string("linear ") + name_of(type) + " " + std::to_string(s.m) + "x" + std::to_string(s.k) +
                      "x" + std::to_string(s.n));
        }
}

TEST_CASE("cuda backend: conv2d, every weight type a conv can have") {
    if (!have_device()) return;
    struct Geo { int64_t cin, cout, h, w, kh, kw, sh, sw, ph, pw, n; };
    const Geo geos[] = {
        {32, 16, 20, 24, 3, 3, 1, 1, 1, 1, 2},   // 3x3 same
        {32, 8, 21, 17, 3, 3, 2, 2, 1, 1, 1},    // stride 2
        {64, 32, 10, 18, 1, 1, 1, 1, 0, 0, 3},   // pointwise
        {32, 8, 13, 11, 3, 3, 2, 1, 0, 1, 2},    // mixed strides and padding
        {3, 24, 28, 42, 14, 14, 14, 14, 0, 0, 2} // patch embed
    };
    // A conv weight (kw, kh, Cin, Cout) is packed in rows of kw elements, so block types never
    // fit one (the graph rejects them); the plain types all do.
    for (DType type : {DType::F32, DType::F16, DType::BF16})
        for (const Geo& g : geos) {
            Case c;
            Tensor* x = c.input(g.w, g.h, g.cin, g.n);
            Tensor* w = c.weight(type, g.kw, g.kh, g.cin, g.cout);
            Tensor* y = conv2d(x, w, c.bias(g.cout), int(g.sh), int(g.sw), int(g.ph), int(g.pw));
            check(c, {y}, 1e-5,
                  std::string("conv2d ") + name_of(type) + " " + std::to_string(g.kh) + "x" + std::to_string(g.kw) +
                      " cin " + std::to_string(g.cin));
        }
}

TEST_CASE("cuda backend: conv2d over scratch-sized images") {
    if (!have_device()) return;
    // im2col of one image exceeds the 256 MB scratch budget (pixel ranges), or fills it (one
    // image per GEMM): both chunking paths.
    const int64_t sizes[][3] = {{500, 480, 1}, {360, 360, 2}};
    for (const auto& s : sizes) {
        Case c;
        Tensor* x = c.input(s[0], s[1], 32, s[2]);
        Tensor* w = c.weight(DType::F32, 3, 3, 32, 8);
        check(c, {conv2d(x, w, c.bias(8), 1, 1)}, 1e-5, "conv2d large " + std::to_string(s[0]));
    }
}

TEST_CASE("cuda backend: conv_transpose2d k = stride, every weight type") {
    if (!have_device()) return;
    for (DType type : kt::all_weight_types())
        for (int k : {2, 4}) {
            Case c;
            const int64_t cin = std::max<int64_t>(k == 2 ? 64 : 32, kt::block_of(type)), cout = k == 2 ? 32 : 16;
            Tensor* x = c.input(18, 10, cin, 2);
            Tensor* w = c.weight(type, cin, k, k, cout);
            check(c, {conv_transpose2d(x, w, c.bias(cout), k), conv_transpose2d(x, w, nullptr, k)}, 1e-5,
                  std::string("conv_transpose2d ") + name_of(type) + " k " + std::to_string(k));
        }
}

namespace {

struct AttnShape { int64_t D, H, lq, lk, B; };

// The three forms the model uses, for one shape: k and v as strided slices of one fused
// (D·H·2, lk, B) tensor; grouped (3 kv batches per query batch from a pool of B + 2); keys
// shared by every batch (stride 0).
std::vector<Tensor*> attention_forms(Case& c, const AttnShape& s) {
    const float scale = 1.0f / std::sqrt(float(s.D));
    Tensor* q = c.input(s.D, s.H, s.lq, s.B, -2, 2);
    Tensor* kv = c.input(2 * s.D * s.H, s.lk, s.B, 1, -2, 2);
    const int64_t ne[4] = {s.D, s.H, s.lk, s.B};
    const size_t nb[4] = {4, size_t(s.D) * 4, size_t(2 * s.D * s.H) * 4, size_t(2 * s.D * s.H * s.lk) * 4};
    std::vector<Tensor*> outs{attention(q, view(kv, ne, nb, 0), view(kv, ne, nb, size_t(s.D * s.H) * 4), scale)};
    Tensor* kp = c.input(s.D, s.H, s.lk, s.B + 2, -2, 2);
    Tensor* vp = c.input(s.D, s.H, s.lk, s.B + 2, -2, 2);
    std::vector<int32_t> groups;
    for (int64_t b = 0; b < s.B; ++b)
        for (int64_t g = 0; g < 3; ++g) groups.push_back(int32_t((b + 2 * g) % (s.B + 2)));
    outs.push_back(attention(q, kp, vp, scale, c.g.own_table(groups), 3));
    Tensor* ks = expand(c.input(s.D, s.H, s.lk, 1), s.D, s.H, s.lk, s.B);
    outs.push_back(attention(q, ks, ks, scale));
    return outs;
}

} // namespace

TEST_CASE("cuda backend: attention, head sizes, strided q/k/v, grouped table") {
    if (!have_device()) return;
    const AttnShape shapes[] = {{12, 2, 37, 37, 2}, {32, 1, 1, 70, 3}, {64, 3, 130, 200, 2}, {96, 2, 24, 24, 1},
                                {128, 2, 65, 33, 2}, {64, 1, 300, 5, 1}};
    for (const AttnShape& s : shapes) {
        Case c;
        check(c, attention_forms(c, s), 2e-6, "attention D " + std::to_string(s.D) + " lq " + std::to_string(s.lq));
    }
}

// The 16-bit precisions take the tensor-core kernel for head size 64 (partial query and key
// tiles, strided and broadcast k/v, the grouped table), with each way of staging the key tiles,
// and the F32 kernel for the others.
TEST_CASE("cuda backend: attention in bf16 and f16 (tensor cores for head size 64)") {
    if (!have_device()) return;
#ifdef DD_WITH_CUDA
    struct RestoreStaging {
        ~RestoreStaging() { cuda::set_attention_staging(cuda::AttnStaging::Auto); }
    } restore;
    const AttnShape shapes[] = {{64, 3, 130, 200, 2}, {64, 2, 64, 64, 1}, {64, 1, 1, 129, 2}, {64, 2, 300, 5, 1},
                                {64, 1, 2000, 1500, 1}, {96, 2, 24, 24, 1}};
    for (cuda::AttnStaging staging : {cuda::AttnStaging::Packed, cuda::AttnStaging::InPlace}) {
        cuda::set_attention_staging(staging);
        const std::string how = staging == cuda::AttnStaging::Packed ? " packed" : " in place";
        for (const char* be : {"cuda:bf16", "cuda:f16"}) {
            const double tol = std::string(be) == "cuda:bf16" ? 2e-2 : 3e-3;
            for (const AttnShape& s : shapes) {
                Case c;
                check(c, attention_forms(c, s), tol,
                      "attention D " + std::to_string(s.D) + " lq " + std::to_string(s.lq) + how, be);
            }
        }
    }
#endif
}

TEST_CASE("cuda backend: a profiled compute times every node once, in run order") {
    if (!have_device()) return;
    Case c;
    Tensor* x = c.input(64, 9);
    Tensor* a = relu(x);
    Tensor* b = exp(reshape(a, 576));  // the reshape is a view: no time of its own
    Tensor* y = linear(reshape(b, 64, 9), c.weight(DType::F32, 64, 16), c.bias(16));
    c.g.output(y);
    Backend* dev = device();
    ComputeOptions opt;
    opt.profile = true;
    dev->compute(c.g, opt);
    const std::vector<NodeTime>& times = dev->node_times();
    REQUIRE(times.size() == 3);
    CHECK(times[0].node == a);
    CHECK(times[1].node == b);
    CHECK(times[2].node == y);
    for (const NodeTime& t : times) CHECK(t.seconds > 0);
    dev->compute(c.g);
    CHECK(dev->node_times().empty());
}

TEST_CASE("cuda backend: GEMM epilogues: bias, activations, LayerScale and residual fused into one pass") {
    if (!have_device()) return;
    for (const char* be : {"cuda", "cuda:bf16"}) {
        const double tol = std::string(be) == "cuda" ? 1e-5 : 2e-2;
        Case c;
        // ViT block tail: residual + gamma · gelu(x Wᵀ + b) (a row partner, then a full one).
        Tensor* x = c.input(96, 50);
        Tensor* res = c.input(64, 50);
        Tensor* gamma = c.input(64);
        Tensor* act = unary(linear(x, c.weight(DType::F16, 96, 64), c.bias(64)), UnaryOp::Gelu);
        Tensor* scaled = mul(act, gamma);
        Tensor* vit = add(res, scaled);
        // DPT residual unit: relu(conv + b) + skip, and a conv output times a row of W values.
        Tensor* img = c.input(20, 12, 32, 2);
        Tensor* relu_cv = relu(conv2d(img, c.weight(DType::F32, 3, 3, 32, 16), c.bias(16), 1, 1));
        Tensor* rcu = add(relu_cv, c.input(20, 12, 16, 2));
        Tensor* row = mul(conv2d(img, c.weight(DType::F32, 1, 1, 32, 8), nullptr, 1, 0), c.input(20));
        // An output ends a chain: the activation (an output itself) is fused, the add reading it is not.
        Tensor* kept = unary(linear(x, c.weight(DType::F32, 96, 24), c.bias(24)), UnaryOp::Silu);
        Tensor* after = add(kept, c.input(24, 50));
        check(c, {vit, rcu, row, kept, after}, tol, std::string("fused epilogues on ") + be, be);
        // Fused nodes run inside their producer: a profiled compute lists none of them.
        ComputeOptions opt;
        opt.profile = true;
        Backend* dev = device(be);
        dev->compute(c.g, opt);
        std::vector<const Tensor*> timed;
        for (const NodeTime& t : dev->node_times()) timed.push_back(t.node);
        for (const Tensor* t : {act, scaled, vit, relu_cv, rcu, row, kept})
            CHECK_MESSAGE(std::find(timed.begin(), timed.end(), t) == timed.end(), t->shape_str() << " was launched");
        CHECK(std::find(timed.begin(), timed.end(), after) != timed.end());
    }
}

TEST_CASE("cuda backend: resize bilinear (both conventions) and bicubic scale") {
    if (!have_device()) return;
    Case c;
    Tensor* x = c.input(7, 5, 3, 2);
    Tensor* big = c.input(20, 16, 2, 2);
    Tensor* grid = c.input(37, 37, 4, 1);
    check(c,
          {resize_bilinear(x, 13, 11, false), resize_bilinear(x, 13, 11, true), resize_bilinear(big, 9, 7, false),
           resize_bilinear(big, 9, 7, true), resize_bilinear(x, 1, 1, true),
           resize_bicubic_scale(grid, 36, 20, 36.0 / 37.0, 20.0 / 37.0), resize_bicubic_scale(x, 15, 9, 15.0 / 7, 9.0 / 5)},
          1e-6, "resize");
}

namespace {

int64_t replays(Backend* be) {
#ifdef DD_WITH_CUDA
    if (auto* cb = dynamic_cast<cuda::CudaBackend*>(be)) return cb->graph_replays();
#endif
    (void)be;
    return -1;
}

// Computes g on both backends and checks `out`.
void compare_once(Backend* dev, Graph& g, Tensor* out, double tol, const std::string& what) {
    auto cpu = make_backend("cpu", 2);
    cpu->compute(g);
    dev->compute(g);
    const double e = rel_diff(read_all(*dev, out), read_all(*cpu, out));
    CHECK_MESSAGE(e <= tol, what << ": rel diff " << e << " > " << tol);
}

void refresh(Tensor* x, uint32_t seed) {
    auto v = ddtest::random_floats(size_t(x->nelements()), seed);
    std::memcpy(x->data, v.data(), v.size() * sizeof(float));
}

} // namespace

TEST_CASE("cuda backend: chained graph, planner reuse, inputs refreshed between computes and graph replays") {
    if (!have_device()) return;
    for (const char* be : {"cuda", "cuda:bf16"}) {
        const double tol = std::string(be) == "cuda" ? 1e-5 : 3e-2;
        Case c;
        Tensor* x = c.input(64, 50, 2);
        Tensor* w1 = c.weight(DType::F16, 64, 128);
        Tensor* w2 = c.weight(DType::Q8_0, 64, 64);
        Tensor* h = x;
        for (int i = 0; i < 4; ++i) {
            Tensor* u = swiglu(linear(layer_norm(h, nullptr, nullptr, 1e-6f), w1, c.bias(128)));
            h = add(h, linear(u, w2, nullptr));
        }
        // An attention node (the tensor-core kernel in bf16) with a grouped table.
        std::vector<int32_t> groups = {1, 0};
        Tensor* q = reshape(h, 64, 1, 50, 2);
        Tensor* out = attention(q, q, q, 0.125f, c.g.own_table(groups), 1);
        Backend* dev = device(be);
        c.g.output(out);
        // Round 0 runs eagerly, round 1 is captured as a CUDA graph, rounds 2-3 replay it: each
        // with new input values, which the device must see.
        const int64_t before = replays(dev);
        for (int round = 0; round < 4; ++round) {
            if (round >= 1) refresh(x, 99 + uint32_t(round));
            compare_once(dev, c.g, out, tol, std::string(be) + " round " + std::to_string(round));
        }
        if (before >= 0) CHECK_MESSAGE(replays(dev) == before + 2, be << ": rounds 2 and 3 replay the graph");
        CHECK(dev->peak_bytes() < dev->naive_bytes());
    }
}

// What a replayed graph has baked in must not outlive the buffers it points to: the table
// buffer (moved when another graph needs a larger one), converted weight copies (rebuilt when
// the host weight changes), and a first run that was cancelled half way.
TEST_CASE("cuda backend: graph replay after the table buffer moves, a weight changes, a cancelled run") {
    Backend* dev = device("cuda:bf16");
    if (!dev) return;
    const double tol = 3e-2;

    // 1. Graph A (a grouped attention) twice, so it is captured; graph B has a smaller arena
    //    and inputs but a far larger table, so only the table buffer moves; then A2, A with
    //    another grouping: it must not replay A's graph, which reads A's old table buffer.
    auto grouped = [](Case& c, std::vector<int32_t> groups, Tensor** q) {
        *q = c.input(64, 4, 128, 3, -2, 2);
        Tensor* o = attention(*q, *q, *q, 0.125f, c.g.own_table(std::move(groups)), 1);
        c.g.output(o);
        return o;
    };
    Case a;
    Tensor* qa = nullptr;
    Tensor* oa = grouped(a, {2, 0, 1}, &qa);
    for (int round = 0; round < 2; ++round) compare_once(dev, a.g, oa, tol, "graph A round " + std::to_string(round));
    Case b;
    const int64_t nb_big = 4096;
    Tensor* qb = b.input(8, 1, 1, nb_big, -2, 2);
    std::vector<int32_t> gb(static_cast<size_t>(nb_big));
    for (int64_t i = 0; i < nb_big; ++i) gb[size_t(i)] = int32_t((i * 7 + 3) % nb_big);
    Tensor* ob = attention(qb, qb, qb, 0.35f, b.g.own_table(gb), 1);
    b.g.output(ob);
    compare_once(dev, b.g, ob, tol, "graph B");
    Case a2;
    Tensor* qa2 = nullptr;
    Tensor* oa2 = grouped(a2, {1, 2, 0}, &qa2);
    compare_once(dev, a2.g, oa2, tol, "graph A2 after B");

    // 2. A linear layer with a Q8_0 weight: eager, captured, replayed; then the host weight
    //    changes in place, and the next compute must use the new values.
    Case w;
    Tensor* xw = w.input(64, 33);
    Tensor* ww = w.weight(DType::Q8_0, 64, 48);
    Tensor* yw = linear(xw, ww, w.bias(48));
    w.g.output(yw);
    for (int round = 0; round < 3; ++round) compare_once(dev, w.g, yw, tol, "weight round " + std::to_string(round));
    {
        std::mt19937 rng(4242);
        kt::Weights fresh = kt::make_weights(rng, DType::Q8_0, 48, 64);
        std::memcpy(ww->data, fresh.bytes.data(), fresh.bytes.size());
    }
    for (int round = 0; round < 3; ++round)
        compare_once(dev, w.g, yw, tol, "new weight round " + std::to_string(round));

    // 3. A first run cancelled after two nodes; the runs after it are complete and right.
    Case k;
    Tensor* xk = k.input(64, 21);
    // (the Q4_0 weight's rows are 64 long: whole blocks of 32)
    Tensor* yk = linear(swiglu(linear(xk, k.weight(DType::F16, 64, 128), k.bias(128))), k.weight(DType::Q4_0, 64, 64),
                        nullptr);
    k.g.output(yk);
    ComputeOptions cancel;
    cancel.progress = [](int done, int, int) { return done < 2; };
    CHECK_THROWS_WITH_AS(dev->compute(k.g, cancel), "cancelled", Error);
    for (int round = 0; round < 4; ++round) compare_once(dev, k.g, yk, tol, "after cancel round " + std::to_string(round));

    // 4. Graphs alike in every node and address, unlike in a leaf's shape: P adds a full
    //    (64, 8) operand, Q broadcasts a (64, 1) one from the same input-buffer offset. Q must
    //    not replay P's graph, whose kernel reads the operand as (64, 8).
    auto added = [](Case& c, int64_t rows_b) {
        Tensor* o = add(c.input(64, 8), c.input(64, rows_b));
        c.g.output(o);
        return o;
    };
    Case p;
    Tensor* op = added(p, 8);
    for (int round = 0; round < 3; ++round) compare_once(dev, p.g, op, tol, "full add round " + std::to_string(round));
    Case q;
    Tensor* oq = added(q, 1);
    const int64_t before_q = replays(dev);
    compare_once(dev, q.g, oq, tol, "broadcast add after the full one");
    if (before_q >= 0) CHECK_MESSAGE(replays(dev) == before_q, "the broadcast add replayed the full add's graph");

#ifdef DD_WITH_CUDA
    // 5. A forced attention staging launches other kernels: a graph captured under the
    //    default is not replayed once the staging changes.
    struct RestoreStaging {
        ~RestoreStaging() { cuda::set_attention_staging(cuda::AttnStaging::Auto); }
    } restore;
    Case s;
    Tensor* qs = s.input(64, 2, 96, 2);
    Tensor* os = attention(qs, qs, qs, 0.125f, nullptr, 1);
    s.g.output(os);
    for (int round = 0; round < 3; ++round) compare_once(dev, s.g, os, tol, "attention round " + std::to_string(round));
    cuda::set_attention_staging(cuda::AttnStaging::InPlace);
    const int64_t before_s = replays(dev);
    compare_once(dev, s.g, os, tol, "attention in place after the default");
    CHECK_MESSAGE(replays(dev) == before_s, "a changed attention staging replayed the old graph");
#endif
}

TEST_CASE("cuda backend: bf16 and f16 precisions") {
    if (!have_device()) return;
    for (const char* be : {"cuda:bf16", "cuda:f16"}) {
        const double tol = std::string(be) == "cuda:bf16" ? 2e-2 : 3e-3;
        for (DType type : {DType::F32, DType::F16, DType::BF16, DType::Q4_0}) {
            Case c;
            Tensor* x = c.input(256, 40, 2);
            Tensor* y = linear(x, c.weight(type, 256, 96), c.bias(96));
            Tensor* img = c.input(20, 12, 32, 2);
            const DType conv_type = dtype_traits(type).quantized ? DType::F16 : type;  // conv rows are kw long
            Tensor* cv = conv2d(img, c.weight(conv_type, 3, 3, 32, 16), c.bias(16), 1, 1);
            Tensor* pw = conv2d(img, c.weight(conv_type, 1, 1, 32, 16), nullptr, 1, 0);
            Tensor* ct = conv_transpose2d(img, c.weight(type, 32, 2, 2, 8), c.bias(8), 2);
            check(c, {y, cv, pw, ct}, tol, std::string("precision ") + name_of(type), be);
        }
    }
}
