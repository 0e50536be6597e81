// HParams <-> GGUF metadata. One field list (visit_fields) drives both directions, so a field
// cannot be written under one key and read under another. Keys: drivingdepth.<section>.<field>.
#include <cstdint>
#include <string>
#include <vector>

#include "model/hparams.h"
#include "tensor/error.h"
#include "tensor/gguf.h"

namespace dd {

namespace {

constexpr const char* kArch = "drivingdepth";

// Calls v.<kind>(key, field) for every field. Optional parts are visited as
// v.part(prefix, present, body): the reader skips `body` when present is false.
template <class V, class HP> void visit_vit(V& v, const std::string& s, HP& p) {
    v.i32(s + "embed_dim", p.embed_dim);
    v.i32(s + "depth", p.depth);
    v.i32(s + "heads", p.heads);
    v.flag(s + "swiglu", p.swiglu);
    v.i32(s + "ffn_hidden", p.ffn_hidden);
    v.i32(s + "patch", p.patch);
    v.i32(s + "pos_grid", p.pos_grid);
    v.f32(s + "interp_offset", p.interp_offset);
    v.i32(s + "alt_start", p.alt_start);
    v.i32(s + "qknorm_start", p.qknorm_start);
    v.i32(s + "rope_start", p.rope_start);
    v.f32(s + "rope_base", p.rope_base);
    v.flag(s + "cat_token", p.cat_token);
    v.i32x4(s + "out_layers", p.out_layers);
    v.f32(s + "block_eps", p.block_eps);
    v.f32(s + "final_eps", p.final_eps);
}

template <class V, class HP> void visit_dpt(V& v, const std::string& s, HP& p) {
    v.part(s, p.present, [&] {
        v.i32(s + "dim_in", p.dim_in);
        v.i32(s + "features", p.features);
        v.i32(s + "output_dim", p.output_dim);
        v.i32x4(s + "out_channels", p.out_channels);
        v.flag(s + "token_norm", p.token_norm);
        v.flag(s + "uv_pos_embed", p.uv_pos_embed);
        v.flag(s + "sky_head", p.sky_head);
        v.flag(s + "prompt", p.prompt);
        v.i32(s + "prompt_channels", p.prompt_channels);
    });
}

template <class V, class HP> void visit_fields(V& v, HP& hp) {
    const std::string p = std::string(kArch) + ".";
    visit_vit(v, p + "anyview.", hp.anyview);
    visit_vit(v, p + "metric.", hp.metric);
    v.part(p + "cam_enc.", hp.cam_enc.present, [&] {
        v.i32(p + "cam_enc.dim_out", hp.cam_enc.dim_out);
        v.i32(p + "cam_enc.heads", hp.cam_enc.heads);
        v.i32(p + "cam_enc.trunk_depth", hp.cam_enc.trunk_depth);
        v.i32(p + "cam_enc.mlp_hidden", hp.cam_enc.mlp_hidden);
    });
    v.part(p + "cam_dec.", hp.cam_dec.present, [&] { v.i32(p + "cam_dec.dim_in", hp.cam_dec.dim_in); });
    visit_dpt(v, p + "anyview_head.", hp.anyview_head);
    visit_dpt(v, p + "metric_head.", hp.metric_head);
    visit_dpt(v, p + "pixscale_head.", hp.pixscale_head);
    v.part(p + "adapter.", hp.adapter.present,
           [&] { v.i32(p + "adapter.prompt_channels", hp.adapter.prompt_channels); });
    const std::string q = p + "pre.";
    v.i32(q + "image_w", hp.pre.image_w);
    v.i32(q + "image_h", hp.pre.image_h);
    v.f32x3(q + "mean", hp.pre.mean);
    v.f32x3(q + "std", hp.pre.std);
    v.f32(q + "sky_threshold", hp.pre.sky_threshold);
    v.f32(q + "sky_cap", hp.pre.sky_cap);
    v.f32(q + "roe_lidar_min", hp.pre.roe_lidar_min);
    v.f32(q + "roe_truncation", hp.pre.roe_truncation);
    v.i32(q + "roe_resolution", hp.pre.roe_resolution);
    v.f32(q + "min_depth", hp.pre.min_depth);
    v.f32(q + "max_depth", hp.pre.max_depth);
    v.str(p + "converter_version", hp.converter_version);
    v.str(p + "source_sha256", hp.source_sha256);
}

struct Writer {
    GgufWriter& w;
    void i32(const std::string& k, int x) { w.set_i32(k, x); }
    void f32(const std::string& k, float x) { w.set_f32(k, x); }
    void flag(const std::string& k, bool x) { w.set_bool(k, x); }
    void str(const std::string& k, const std::string& x) { w.set_str(k, x); }
    void i32x4(const std::string& k, const std::array<int, 4>& a) { w.set_arr_i32(k, {a[0], a[1], a[2], a[3]}); }
    void f32x3(const std::string& k, const std::array<float, 3>& a) { w.set_arr_f32(k, {a[0], a[1], a[2]}); }
    template <class F> void part(const std::string& s, bool present, F&& body) {
        w.set_bool(s + "present", present);
        body();  // absent parts still get their (zero) fields, so every file has the same keys
    }
};

struct Reader {
    const GgufFile& f;
    void i32(const std::string& k, int& x) { x = f.get<int32_t>(k); }
    void f32(const std::string& k, float& x) { x = f.get<float>(k); }
    void flag(const std::string& k, bool& x) { x = f.get<bool>(k); }
    void str(const std::string& k, std::string& x) { x = f.get<std::string>(k); }
    void i32x4(const std::string& k, std::array<int, 4>& a) {
        std::vector<int32_t> v = f.get<std::vector<int32_t>>(k);
        if (v.size() != 4) fail("%s: metadata key '%s' has %zu elements, expected 4", f.path().c_str(), k.c_str(), v.size());
        for (int i = 0; i < 4; i++) a[i] = v[i];
    }
    void f32x3(const std::string& k, std::array<float, 3>& a) {
        std::vector<float> v = f.get<std::vector<float>>(k);
        if (v.size() != 3) fail("%s: metadata key '%s' has %zu elements, expected 3", f.path().c_str(), k.c_str(), v.size());
        for (int i = 0; i < 3; i++) a[i] = v[i];
    }
    template <class F> void part(const std::string& s, bool& present, F&& body) {
        present = f.get<bool>(s + "present");
        if (present) body();  // fields of an absent part are not needed
    }
};

// ---- validation: every message names the file and the offending key ----------------------

struct Validator {
    const std::string& file;
    const std::string p = std::string(kArch) + ".";

    [[noreturn]] void bad(const std::string& key, const std::string& why) const {
        fail("%s: metadata key '%s%s' %s", file.c_str(), p.c_str(), key.c_str(), why.c_str());
    }
    void positive(const std::string& key, double v) const {
        if (!(v > 0)) bad(key, strfmt("= %g must be positive", v));
    }
    // -1 (off) or a block index of a backbone with `depth` blocks.
    void block_or_off(const std::string& key, int v, int depth) const {
        if (v < -1 || v >= depth) bad(key, strfmt("= %d must be -1 (off) or a block index in [0, %d)", v, depth));
    }

    void vit(const std::string& s, const VitParams& v) const {
        positive(s + "embed_dim", v.embed_dim);
        positive(s + "depth", v.depth);
        positive(s + "heads", v.heads);
        if (v.embed_dim % v.heads != 0)
            bad(s + "heads", strfmt("= %d does not divide %s%sembed_dim = %d", v.heads, p.c_str(), s.c_str(), v.embed_dim));
        positive(s + "ffn_hidden", v.ffn_hidden);
        positive(s + "patch", v.patch);
        positive(s + "pos_grid", v.pos_grid);
        positive(s + "block_eps", v.block_eps);
        positive(s + "final_eps", v.final_eps);
        block_or_off(s + "alt_start", v.alt_start, v.depth);
        block_or_off(s + "qknorm_start", v.qknorm_start, v.depth);
        block_or_off(s + "rope_start", v.rope_start, v.depth);
        if (v.rope_start >= 0) {
            positive(s + "rope_base", v.rope_base);
            if (v.head_dim() % 4 != 0)
                bad(s + "rope_start", strfmt("= %d needs a head dim divisible by 4 (2-D RoPE), got %d", v.rope_start,
                                              v.head_dim()));
        }
        for (int i = 0; i < 4; i++) {
            int l = v.out_layers[i];
            if (l < 0 || l >= v.depth)
                bad(s + "out_layers", strfmt("[%d] = %d is outside the %d blocks [0, %d)", i, l, v.depth, v.depth));
            if (i > 0 && l <= v.out_layers[i - 1])
                bad(s + "out_layers", strfmt("[%d] = %d is not after [%d] = %d", i, l, i - 1, v.out_layers[i - 1]));
        }
    }

    void dpt(const std::string& s, const DptParams& d, int backbone_out_dim) const {
        if (!d.present) return;
        if (d.dim_in != backbone_out_dim)
            bad(s + "dim_in", strfmt("= %d does not match the backbone's feature width %d", d.dim_in, backbone_out_dim));
        positive(s + "features", d.features);
        if (d.features % 2 != 0) bad(s + "features", strfmt("= %d must be even (output_conv1 halves it)", d.features));
        positive(s + "output_dim", d.output_dim);
        for (int i = 0; i < 4; i++)
            if (d.out_channels[i] <= 0) bad(s + "out_channels", strfmt("[%d] = %d must be positive", i, d.out_channels[i]));
        if (d.prompt) positive(s + "prompt_channels", d.prompt_channels);
    }

    void all(const HParams& hp) const {
        vit("anyview.", hp.anyview);
        vit("metric.", hp.metric);
        const int any_out = hp.anyview.embed_dim * (hp.anyview.cat_token ? 2 : 1);
        const int met_out = hp.metric.embed_dim * (hp.metric.cat_token ? 2 : 1);
        if (!hp.anyview_head.present) bad("anyview_head.present", "is false: the any-view depth head is required");
        if (!hp.metric_head.present) bad("metric_head.present", "is false: the metric (sky) head is required");
        dpt("anyview_head.", hp.anyview_head, any_out);
        dpt("metric_head.", hp.metric_head, met_out);
        dpt("pixscale_head.", hp.pixscale_head, any_out);
        if (hp.cam_enc.present) {
            if (hp.cam_enc.dim_out != hp.anyview.embed_dim)
                bad("cam_enc.dim_out", strfmt("= %d does not match %sanyview.embed_dim = %d", hp.cam_enc.dim_out,
                                              p.c_str(), hp.anyview.embed_dim));
            positive("cam_enc.heads", hp.cam_enc.heads);
            if (hp.cam_enc.dim_out % hp.cam_enc.heads != 0)
                bad("cam_enc.heads", strfmt("= %d does not divide %scam_enc.dim_out = %d", hp.cam_enc.heads, p.c_str(),
                                            hp.cam_enc.dim_out));
            positive("cam_enc.trunk_depth", hp.cam_enc.trunk_depth);
            positive("cam_enc.mlp_hidden", hp.cam_enc.mlp_hidden);
        }
        if (hp.cam_dec.present && hp.cam_dec.dim_in != any_out)
            bad("cam_dec.dim_in", strfmt("= %d does not match the any-view feature width %d", hp.cam_dec.dim_in, any_out));
        if (hp.adapter.present != hp.pixscale_head.present)
            bad("adapter.present", strfmt("= %s but %spixscale_head.present = %s: the adapter and the pixel-scale "
                                          "head come together",
                                          hp.adapter.present ? "true" : "false", p.c_str(),
                                          hp.pixscale_head.present ? "true" : "false"));
        if (hp.adapter.present) positive("adapter.prompt_channels", hp.adapter.prompt_channels);
        const PreprocParams& q = hp.pre;
        positive("pre.image_w", q.image_w);
        positive("pre.image_h", q.image_h);
        for (int c = 0; c < 3; c++)
            if (!(q.std[c] > 0)) bad("pre.std", strfmt("[%d] = %g must be positive", c, q.std[c]));
        if (q.image_w % hp.anyview.patch != 0 || q.image_h % hp.anyview.patch != 0)
            bad("pre.image_w", strfmt("x image_h = %dx%d is not a multiple of the patch size %d", q.image_w, q.image_h,
                                      hp.anyview.patch));
        positive("pre.sky_cap", q.sky_cap);
        positive("pre.roe_resolution", q.roe_resolution);
        positive("pre.max_depth", q.max_depth);
    }
};

} // namespace

void validate_hparams(const HParams& hp, const std::string& source) { Validator{source}.all(hp); }

void write_hparams(GgufWriter& w, const HParams& hp) {
    validate_hparams(hp, "hyper-parameters to write");
    if (!w.has("general.architecture")) w.set_str("general.architecture", kArch);
    Writer v{w};
    visit_fields(v, hp);
}

HParams read_hparams(const GgufFile& f) {
    const std::string arch = f.get<std::string>("general.architecture");
    if (arch != kArch)
        fail("%s: metadata key 'general.architecture' = '%s', expected '%s'", f.path().c_str(), arch.c_str(), kArch);
    HParams hp;
    Reader v{f};
    visit_fields(v, hp);
    Validator{f.path()}.all(hp);
    return hp;
}

} // namespace dd
