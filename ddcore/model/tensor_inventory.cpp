#include "model/tensor_inventory.h"

#include "model/tensor_names.h"
#include "tensor/error.h"

namespace dd {

namespace {

constexpr int kHeadFeatures2 = 32;   // DPT / DualDPT output_conv2 width (fixed in upstream code)
constexpr int kPoseDims = 9;         // CameraEnc input: t(3) + quaternion(4) + fov(2)
const int kDepthEncoderWidths[3] = {64, 128, 256};

// Appends specs under one upstream prefix; `origin` describes the hyper-parameters in force.
struct Builder {
    std::vector<TensorSpec>& out;
    std::string prefix;

    void add(const std::string& name, std::vector<int64_t> shape, TensorKind kind, const std::string& origin) {
        TensorSpec s;
        s.key = prefix + name;
        MappedName m = map_upstream_name(s.key);
        DD_CHECK(m.status == NameStatus::Mapped);
        s.gguf = m.gguf;
        s.shape = std::move(shape);
        s.kind = kind;
        s.origin = origin;
        out.push_back(std::move(s));
    }
    void linear(const std::string& name, int64_t o, int64_t i, const std::string& origin) {
        add(name + ".weight", {o, i}, TensorKind::Linear, origin);
        add(name + ".bias", {o}, TensorKind::Bias, origin);
    }
    void conv(const std::string& name, int64_t o, int64_t i, int64_t k, const std::string& origin, bool bias = true) {
        add(name + ".weight", {o, i, k, k}, TensorKind::Conv, origin);
        if (bias) add(name + ".bias", {o}, TensorKind::Bias, origin);
    }
    void conv_t(const std::string& name, int64_t i, int64_t o, int64_t k, const std::string& origin) {
        add(name + ".weight", {i, o, k, k}, TensorKind::ConvTranspose, origin);
        add(name + ".bias", {o}, TensorKind::Bias, origin);
    }
    void norm(const std::string& name, int64_t c, const std::string& origin) {
        add(name + ".weight", {c}, TensorKind::NormWeight, origin);
        add(name + ".bias", {c}, TensorKind::NormBias, origin);
    }
    void scale(const std::string& name, int64_t c, const std::string& origin) {
        add(name + ".gamma", {c}, TensorKind::LayerScale, origin);
    }
};

std::string kv(const std::string& section, const char* field, long long v) {
    return strfmt("drivingdepth.%s.%s = %lld", section.c_str(), field, v);
}

// Pre-norm transformer FFN: SwiGLU (w12 fused gate+up, w3) or GELU MLP (fc1, fc2).
void ffn(Builder& b, const std::string& blk, bool swiglu, int64_t e, int64_t hidden, const std::string& origin) {
    if (swiglu) {
        b.linear(blk + "mlp.w12", 2 * hidden, e, origin);
        b.linear(blk + "mlp.w3", e, hidden, origin);
    } else {
        b.linear(blk + "mlp.fc1", hidden, e, origin);
        b.linear(blk + "mlp.fc2", e, hidden, origin);
    }
}

void vit(std::vector<TensorSpec>& out, const std::string& prefix, const std::string& sec, const VitParams& v) {
    Builder b{out, prefix};
    const int64_t e = v.embed_dim;
    const std::string oe = kv(sec, "embed_dim", e);
    const std::string oh = oe + ", " + kv(sec, "ffn_hidden", v.ffn_hidden);
    b.add("cls_token", {1, 1, e}, TensorKind::Embedding, oe);
    if (v.alt_start >= 0)  // the learned camera token exists only with alternating attention
        b.add("camera_token", {1, 2, e}, TensorKind::Embedding, oe + ", " + kv(sec, "alt_start", v.alt_start));
    b.add("pos_embed", {1, 1 + int64_t(v.pos_grid) * v.pos_grid, e}, TensorKind::Embedding,
          oe + ", " + kv(sec, "pos_grid", v.pos_grid));
    b.conv("patch_embed.proj", e, 3, v.patch, oe + ", " + kv(sec, "patch", v.patch));
    for (int i = 0; i < v.depth; i++) {
        const std::string blk = "blocks." + std::to_string(i) + ".";
        const std::string od = oe + ", " + kv(sec, "depth", v.depth);
        b.norm(blk + "norm1", e, od);
        b.linear(blk + "attn.qkv", 3 * e, e, od);
        if (v.qknorm_start >= 0 && i >= v.qknorm_start) {
            const std::string oq =
                oe + ", " + kv(sec, "heads", v.heads) + ", " + kv(sec, "qknorm_start", v.qknorm_start);
            b.norm(blk + "attn.q_norm", v.head_dim(), oq);
            b.norm(blk + "attn.k_norm", v.head_dim(), oq);
        }
        b.linear(blk + "attn.proj", e, e, od);
        b.scale(blk + "ls1", e, od);
        b.norm(blk + "norm2", e, od);
        ffn(b, blk, v.swiglu, e, v.ffn_hidden, oh);
        b.scale(blk + "ls2", e, od);
    }
    b.norm("norm", e, oe);
}

void adapter(std::vector<TensorSpec>& out, const HParams& hp) {
    Builder b{out, "da3.backbone.pretrained."};
    const VitParams& v = hp.anyview;
    const int64_t e = v.embed_dim, hd = v.head_dim();
    const std::string oe = kv("anyview", "embed_dim", e);
    const std::string oh = oe + ", " + kv("anyview", "ffn_hidden", v.ffn_hidden);
    const std::string oq = oe + ", " + kv("anyview", "heads", v.heads);
    // cross_attn_blocks_v2.0: image tokens (query) attend to [camera token, depth tokens]
    const std::string x0 = "cross_attn_blocks_v2.0.";
    b.norm(x0 + "norm1", e, oe);
    b.norm(x0 + "norm_ctx", e, oe);
    b.linear(x0 + "attn.q", e, e, oe);
    b.linear(x0 + "attn.kv", 2 * e, e, oe);
    b.norm(x0 + "attn.q_norm", hd, oq);
    b.norm(x0 + "attn.k_norm", hd, oq);
    b.linear(x0 + "attn.proj", e, e, oe);
    b.scale(x0 + "ls1", e, oe);
    b.norm(x0 + "norm2", e, oe);
    ffn(b, x0, v.swiglu, e, v.ffn_hidden, oh);
    b.scale(x0 + "ls2", e, oe);
    // cross_attn_blocks_v2.1: adjacency-constrained cross-view / cross-frame self attention
    const std::string x1 = "cross_attn_blocks_v2.1.";
    b.norm(x1 + "norm1", e, oe);
    b.linear(x1 + "attn.q_proj", e, e, oe);
    b.linear(x1 + "attn.kv_proj", 2 * e, e, oe);
    b.norm(x1 + "attn.q_norm", hd, oq);
    b.norm(x1 + "attn.k_norm", hd, oq);
    b.linear(x1 + "attn.proj", e, e, oe);
    b.scale(x1 + "ls1", e, oe);
    b.norm(x1 + "norm2", e, oe);
    ffn(b, x1, v.swiglu, e, v.ffn_hidden, oh);
    b.scale(x1 + "ls2", e, oe);
    // depth_encoder: three 3x3 convs (Sequential indices 0, 2, 4) and a patch embedding (6)
    const std::string op = kv("adapter", "prompt_channels", hp.adapter.prompt_channels);
    int64_t cin = hp.adapter.prompt_channels;
    for (int i = 0; i < 3; i++) {
        b.conv("depth_encoder." + std::to_string(2 * i), kDepthEncoderWidths[i], cin, 3, i == 0 ? op : oe);
        cin = kDepthEncoderWidths[i];
    }
    b.conv("depth_encoder.6.proj", e, cin, v.patch, oe + ", " + kv("anyview", "patch", v.patch));
}

void dpt(std::vector<TensorSpec>& out, const std::string& prefix, const std::string& sec, const DptParams& d) {
    Builder b{out, prefix};
    const int64_t f = d.features;
    const std::string of = kv(sec, "features", f);
    auto oc_origin = [&](int k) { return strfmt("drivingdepth.%s.out_channels[%d] = %d", sec.c_str(), k, d.out_channels[k]); };
    if (d.token_norm) b.norm("norm", d.dim_in, kv(sec, "dim_in", d.dim_in) + ", token_norm = true");
    for (int k = 0; k < 4; k++)
        b.conv("projects." + std::to_string(k), d.out_channels[k], d.dim_in, 1,
               oc_origin(k) + ", " + kv(sec, "dim_in", d.dim_in));
    b.conv_t("resize_layers.0", d.out_channels[0], d.out_channels[0], 4, oc_origin(0));
    b.conv_t("resize_layers.1", d.out_channels[1], d.out_channels[1], 2, oc_origin(1));
    b.conv("resize_layers.3", d.out_channels[3], d.out_channels[3], 3, oc_origin(3));  // index 2 is Identity
    if (d.prompt) b.add("scratch.scale_coff", {}, TensorKind::Scalar, kv(sec, "prompt", 1));
    for (int k = 0; k < 4; k++)
        b.conv("scratch.layer" + std::to_string(k + 1) + "_rn", f, d.out_channels[k], 3, of + ", " + oc_origin(k),
               /*bias=*/false);
    for (int r = 1; r <= 4; r++) {
        const std::string ref = "scratch.refinenet" + std::to_string(r) + ".";
        if (r < 4) {  // the coarsest fusion block has no lateral input, hence no resConfUnit1
            b.conv(ref + "resConfUnit1.conv1", f, f, 3, of);
            b.conv(ref + "resConfUnit1.conv2", f, f, 3, of);
        }
        b.conv(ref + "resConfUnit2.conv1", f, f, 3, of);
        b.conv(ref + "resConfUnit2.conv2", f, f, 3, of);
        if (d.prompt) {
            b.conv(ref + "resConfUnit_depth.0", f, d.prompt_channels, 3, of + ", " + kv(sec, "prompt_channels", d.prompt_channels));
            b.conv(ref + "resConfUnit_depth.2", f, f, 3, of);
            b.conv(ref + "resConfUnit_depth.4", f, f, 3, of);
        }
        b.conv(ref + "out_conv", f, f, 1, of);
    }
    b.conv("scratch.output_conv1", f / 2, f, 3, of);
    const std::string oo = kv(sec, "output_dim", d.output_dim);
    if (d.prompt) {
        b.conv("scratch.scale_output_conv2.0", kHeadFeatures2, f / 2, 1, of);
        b.conv("scratch.scale_output_conv2.2", kHeadFeatures2, kHeadFeatures2, 3, of);
        b.conv("scratch.scale_output_conv2.4", d.output_dim, kHeadFeatures2, 1, oo);
    } else {
        b.conv("scratch.output_conv2.0", kHeadFeatures2, f / 2, 3, of);
        b.conv("scratch.output_conv2.2", d.output_dim, kHeadFeatures2, 1, oo);
    }
    if (d.sky_head) {
        b.conv("scratch.sky_output_conv2.0", kHeadFeatures2, f / 2, 3, of);
        b.conv("scratch.sky_output_conv2.2", 1, kHeadFeatures2, 1, kv(sec, "sky_head", 1));
    }
}

void cam_enc(std::vector<TensorSpec>& out, const CamEncParams& c) {
    Builder b{out, "da3.cam_enc."};
    const int64_t e = c.dim_out;
    const std::string oe = kv("cam_enc", "dim_out", e);
    b.linear("pose_branch.fc1", e / 2, kPoseDims, oe);
    b.linear("pose_branch.fc2", e, e / 2, oe);
    b.norm("token_norm", e, oe);
    for (int j = 0; j < c.trunk_depth; j++) {
        const std::string t = "trunk." + std::to_string(j) + ".";
        const std::string od = oe + ", " + kv("cam_enc", "trunk_depth", c.trunk_depth);
        b.norm(t + "norm1", e, od);
        b.linear(t + "attn.qkv", 3 * e, e, od);
        b.linear(t + "attn.proj", e, e, od);
        b.scale(t + "ls1", e, od);
        b.norm(t + "norm2", e, od);
        const std::string om = oe + ", " + kv("cam_enc", "mlp_hidden", c.mlp_hidden);
        b.linear(t + "mlp.fc1", c.mlp_hidden, e, om);
        b.linear(t + "mlp.fc2", e, c.mlp_hidden, om);
        b.scale(t + "ls2", e, od);
    }
    b.norm("trunk_norm", e, oe);
}

void cam_dec(std::vector<TensorSpec>& out, const CamDecParams& c) {
    Builder b{out, "da3.cam_dec."};
    const int64_t d = c.dim_in;
    const std::string o = kv("cam_dec", "dim_in", d);
    b.linear("backbone.0", d, d, o);
    b.linear("backbone.2", d, d, o);
    b.linear("fc_t", 3, d, o);
    b.linear("fc_qvec", 4, d, o);
    b.linear("fc_fov.0", 2, d, o);
}

} // namespace

const char* tensor_kind_name(TensorKind k) {
    switch (k) {
    case TensorKind::Linear: return "linear";
    case TensorKind::Conv: return "conv";
    case TensorKind::ConvTranspose: return "conv-transpose";
    case TensorKind::NormWeight: return "norm weight";
    case TensorKind::NormBias: return "norm bias";
    case TensorKind::Bias: return "bias";
    case TensorKind::LayerScale: return "layer scale";
    case TensorKind::Embedding: return "embedding";
    case TensorKind::Scalar: return "scalar";
    }
    return "?";
}

int64_t TensorSpec::numel() const {
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    return n;
}

std::string shape_string(const std::vector<int64_t>& s) {
    std::string r = "(";
    for (size_t i = 0; i < s.size(); i++) r += (i ? ", " : "") + std::to_string(s[i]);
    if (s.size() == 1) r += ",";
    return r + ")";
}

std::vector<TensorSpec> model_tensors(const HParams& hp) {
    std::vector<TensorSpec> out;
    vit(out, "da3.backbone.pretrained.", "anyview", hp.anyview);
    if (hp.adapter.present) adapter(out, hp);
    if (hp.anyview_head.present) dpt(out, "da3.head.", "anyview_head", hp.anyview_head);
    if (hp.pixscale_head.present) dpt(out, "da3.pix_scale_head.", "pixscale_head", hp.pixscale_head);
    if (hp.cam_enc.present) cam_enc(out, hp.cam_enc);
    if (hp.cam_dec.present) cam_dec(out, hp.cam_dec);
    vit(out, "da3_metric.backbone.pretrained.", "metric", hp.metric);
    if (hp.metric_head.present) dpt(out, "da3_metric.head.", "metric_head", hp.metric_head);
    return out;
}

std::vector<int64_t> gguf_ne(TensorKind kind, const std::vector<int64_t>& shape) {
    std::vector<int64_t> s = shape;
    if (kind == TensorKind::Embedding)
        while (s.size() > 1 && s.front() == 1) s.erase(s.begin());
    if (s.empty()) return {1};
    if (kind == TensorKind::ConvTranspose) {
        DD_CHECK(s.size() == 4 && s[2] == s[3]);
        return {s[0], s[3], s[2], s[1]};  // {in, kw, kh, out}
    }
    return std::vector<int64_t>(s.rbegin(), s.rend());
}

} // namespace dd
