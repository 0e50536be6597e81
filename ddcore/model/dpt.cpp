#include "dpt.h"

#include <cmath>

#include "tensor/error.h"

namespace dd {

std::vector<float> uv_embedding(int C, int w, int h, double aspect) {
    const double diag = std::sqrt(aspect * aspect + 1.0), span_x = aspect / diag, span_y = 1.0 / diag;
    const int q = C / 4;
    auto lin = [](double span, int n, int i) {
        const double lo = -span * (n - 1) / n;
        return n > 1 ? lo + (2 * -lo) * i / (n - 1) : lo;
    };
    std::vector<float> e(size_t(C) * size_t(w) * size_t(h));
    for (int c = 0; c < C; ++c) {
        const int block = c / q, m = c % q;
        const double omega = std::pow(100.0, -double(m) / double(q));
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const double coord = block < 2 ? lin(span_x, w, x) : lin(span_y, h, y);
                const double v = block % 2 == 0 ? std::sin(coord * omega) : std::cos(coord * omega);
                e[(size_t(c) * size_t(h) + size_t(y)) * size_t(w) + size_t(x)] = float(v * 0.1);
            }
    }
    return e;
}

namespace {

Tensor* add_uv(Tensor* x, double aspect) {
    const int w = int(x->ne[0]), h = int(x->ne[1]), C = int(x->ne[2]);
    return add(x, x->graph->constant(uv_embedding(C, w, h, aspect), w, h, C, 1, "uv_embedding"));
}

// RCU(z) = z + conv2(relu(conv1(relu(z)))), pre-activation.
Tensor* residual_conv_unit(const Module& m, Tensor* z) {
    return add(z, conv2d(m["conv2"], relu(conv2d(m["conv1"], relu(z), 1, 1)), 1, 1));
}

// resConfUnit_depth: conv3(relu(conv2(relu(conv1(prompt))))) at y's size, added to y.
Tensor* add_prompt(const Module& m, Tensor* y, Tensor* prompt) {
    Tensor* pr = resize_bilinear(prompt, y->ne[0], y->ne[1], true);
    Tensor* r = conv2d(m["4"], relu(conv2d(m["2"], relu(conv2d(m["0"], pr, 1, 1)), 1, 1)), 1, 1);
    return add(y, r);
}

// The shared trunk, ending after output_conv1 resized to the image size: (W, H, F/2, S).
Tensor* dpt_trunk(const Module& m, const DptParams& p, const HeadInput& in, bool uv) {
    const double aspect = double(in.W) / double(in.H);
    const int64_t S = in.feats[0]->ne[2];
    Tensor* lat[4];
    for (int k = 0; k < 4; ++k) {
        Tensor* f = in.feats[size_t(k)];
        if (p.token_norm) f = layer_norm(m["norm"], f, 1e-5f);
        f = linear(m["projects"][k], f);                                              // (oc, P, S)
        f = reshape(cont(permute(f, 1, 0, 2, 3)), in.pw, in.ph, p.out_channels[size_t(k)], S);  // map
        if (uv) f = add_uv(f, aspect);
        const Module rl = m["resize_layers"][k];
        if (k == 0) f = conv_transpose2d(f, rl.weight(), rl.bias(), 4);
        if (k == 1) f = conv_transpose2d(f, rl.weight(), rl.bias(), 2);
        if (k == 3) f = conv2d(rl, f, 2, 1);
        lat[k] = conv2d(f, m["layer" + std::to_string(k + 1) + "_rn"].weight(), nullptr, 1, 1);
    }
    // Top-down fusion: refinenet4 (no lateral RCU) … refinenet1, each upsampled to the next size.
    Tensor* y = nullptr;
    for (int r = 4; r >= 1; --r) {
        const Module rn = m["ref" + std::to_string(r)];
        Tensor* l = lat[r - 1];
        y = y ? add(y, residual_conv_unit(rn["rcu1"], l)) : l;
        y = residual_conv_unit(rn["rcu2"], y);
        if (p.prompt) y = add_prompt(rn["rcu_depth"], y, in.prompt);
        const int64_t tw = r > 1 ? lat[r - 2]->ne[0] : 2 * y->ne[0], th = r > 1 ? lat[r - 2]->ne[1] : 2 * y->ne[1];
        y = conv2d(rn["out_conv"], resize_bilinear(y, tw, th, true), 1, 0);
    }
    y = resize_bilinear(conv2d(m["output_conv1"], y, 1, 1), in.W, in.H, true);
    return uv ? add_uv(y, aspect) : y;
}

void check_input(const DptParams& p, const HeadInput& in, const char* what) {
    if (!p.present) fail("the model has no %s", what);
    if (in.feats.size() != 4) fail("%s: expected 4 feature levels, got %zu", what, in.feats.size());
}

// conv 3×3 → ReLU → conv 1×1, the output_conv2 / sky_output_conv2 pattern.
Tensor* conv3_relu_conv1(const Module& m, Tensor* y) { return conv2d(m["2"], relu(conv2d(m["0"], y, 1, 1)), 1, 0); }

Tensor* channel(Tensor* x, int c) { return slice(x, 2, c, c + 1); }

} // namespace

DualDptOutputs dualdpt_forward(const Module& m, const DptParams& p, const HeadInput& in) {
    check_input(p, in, "DualDPT head");
    Tensor* logits = conv3_relu_conv1(m["output_conv2"], dpt_trunk(m, p, in, p.uv_pos_embed));
    return {exp(channel(logits, 0)), unary(channel(logits, 1), UnaryOp::ExpP1)};
}

MetricDptOutputs metric_dpt_forward(const Module& m, const DptParams& p, const HeadInput& in, bool want_depth) {
    check_input(p, in, "metric DPT head");
    Tensor* y = dpt_trunk(m, p, in, p.uv_pos_embed);
    MetricDptOutputs out{nullptr, nullptr};
    if (want_depth) out.depth = exp(conv3_relu_conv1(m["output_conv2"], y));
    if (p.sky_head) out.sky = relu(conv3_relu_conv1(m["sky_output_conv2"], y));
    return out;
}

PixScaleOutputs pixscale_forward(const Module& m, const DptParams& p, const HeadInput& in) {
    check_input(p, in, "pixel-scale head");
    if (!in.prompt) fail("the pixel-scale head needs the prompt");
    Tensor* y = dpt_trunk(m, p, in, false);
    const Module so = m["scale_output_conv2"];
    Tensor* logits = conv2d(so["4"], relu(conv2d(so["2"], relu(conv2d(so["0"], y, 1, 0)), 1, 1)), 1, 0);
    const float alpha = m.scalar("scale_coff");
    // S_pix = exp(α(2σ(x) − 1)), C = σ(c).
    Tensor* scale = exp(affine(sigmoid(channel(logits, 0)), 2 * alpha, -alpha));
    return {logits, scale, sigmoid(channel(logits, 1))};
}

} // namespace dd
