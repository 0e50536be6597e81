#include "upstream_config.h"

#include <fstream>
#include <nlohmann/json.hpp>

#include "presets.h"
#include "tensor/error.h"

namespace dd {

namespace {

using nlohmann::json;

// One module's constructor arguments, e.g. effective_constructor_args["anyview.head (DualDPT)"].
struct Section {
    const json* j = nullptr;
    std::string src, label, cls;  // config file, full key, class name ("DualDPT")

    explicit operator bool() const { return j != nullptr; }
    std::string where(const char* field) const {
        return strfmt("%s: effective_constructor_args['%s'].%s", src.c_str(), label.c_str(), field);
    }
    const json* field(const char* f) const { return j->contains(f) ? &(*j)[f] : nullptr; }
    const json& need(const char* f) const {
        const json* v = field(f);
        if (!v) fail("%s is missing", where(f).c_str());
        return *v;
    }
    int integer(const json& v, const char* f) const {
        if (!v.is_number_integer()) fail("%s is %s, expected an integer", where(f).c_str(), v.dump().c_str());
        return v.get<int>();
    }
    int i(const char* f) const { return integer(need(f), f); }
    int i(const char* f, int def) const { return field(f) ? integer(*field(f), f) : def; }
    float num(const char* f, float def) const {
        const json* v = field(f);
        if (!v) return def;
        if (!v->is_number()) fail("%s is %s, expected a number", where(f).c_str(), v->dump().c_str());
        return v->get<float>();
    }
    bool flag(const char* f, bool def) const {
        const json* v = field(f);
        if (!v) return def;
        if (!v->is_boolean()) fail("%s is %s, expected true or false", where(f).c_str(), v->dump().c_str());
        return v->get<bool>();
    }
    std::string str(const char* f, const std::string& def) const {
        const json* v = field(f);
        if (!v) return def;
        if (!v->is_string()) fail("%s is %s, expected a string", where(f).c_str(), v->dump().c_str());
        return v->get<std::string>();
    }
    std::array<int, 4> four(const char* f) const {
        const json& v = need(f);
        if (!v.is_array() || v.size() != 4) fail("%s is %s, expected 4 integers", where(f).c_str(), v.dump().c_str());
        std::array<int, 4> r{};
        for (int k = 0; k < 4; k++) r[k] = integer(v[k], f);
        return r;
    }
};

// Finds the section whose key, before " (Class...)", is exactly `module`.
Section find_section(const json& eca, const std::string& src, const std::string& module) {
    Section s;
    for (auto it = eca.begin(); it != eca.end(); ++it) {
        const std::string& k = it.key();
        const size_t paren = k.find(" (");
        if (k.substr(0, paren) != module) continue;
        if (!it.value().is_object()) fail("%s: effective_constructor_args['%s'] is not an object", src.c_str(), k.c_str());
        s.j = &it.value();
        s.src = src;
        s.label = k;
        if (paren != std::string::npos) {
            size_t b = paren + 2, e = k.find_first_of(" ,)", b);
            s.cls = k.substr(b, e - b);
        }
        return s;
    }
    return s;
}

Section need_section(const json& eca, const std::string& src, const std::string& module) {
    Section s = find_section(eca, src, module);
    if (!s) fail("%s: effective_constructor_args has no '%s (...)' section", src.c_str(), module.c_str());
    return s;
}

struct VitSize {
    int embed_dim, depth, heads;
    bool swiglu;
};

// The upstream factories hard-code these; the fixtures replace them via tiny_vit_factories.
bool builtin_vit(const std::string& name, VitSize* out) {
    if (name == "vitg" || name == "vitg_sp") *out = {1536, 40, 24, true};
    else if (name == "vitl") *out = {1024, 24, 16, false};
    else if (name == "vitb") *out = {768, 12, 12, false};
    else if (name == "vits") *out = {384, 12, 6, false};
    else return false;
    return true;
}

// tiny_vit_factories entries are keyed like "vit_giant2 (used by name vitg_sp, ffn swiglufused)".
bool factory_vit(const json& root, const std::string& src, const std::string& name, VitSize* out) {
    if (!root.contains("tiny_vit_factories")) return false;
    const json& f = root["tiny_vit_factories"];
    for (auto it = f.begin(); it != f.end(); ++it) {
        const std::string& k = it.key();
        if (k.find("name " + name + ",") == std::string::npos && k.find("name " + name + ")") == std::string::npos)
            continue;
        Section s{&it.value(), src, k, ""};
        auto where = [&](const char* fld) { return strfmt("%s: tiny_vit_factories['%s'].%s", src.c_str(), k.c_str(), fld); };
        for (const char* fld : {"embed_dim", "depth", "num_heads"})
            if (!s.field(fld) || !s.field(fld)->is_number_integer()) fail("%s must be an integer", where(fld).c_str());
        out->embed_dim = (*s.j)["embed_dim"].get<int>();
        out->depth = (*s.j)["depth"].get<int>();
        out->heads = (*s.j)["num_heads"].get<int>();
        if (k.find("ffn swiglu") != std::string::npos) out->swiglu = true;
        else if (k.find("ffn mlp") != std::string::npos) out->swiglu = false;
        return true;
    }
    return false;
}

// The SwiGLU hidden size rule of the upstream SwiGLUFFNFused.
int swiglu_hidden(int embed_dim, float mlp_ratio) {
    const int h = int(float(embed_dim) * mlp_ratio);
    return (int(h * 2 / 3) + 7) / 8 * 8;
}

VitParams vit_from(const json& root, const json& eca, const std::string& src, const std::string& branch) {
    const Section net = need_section(eca, src, branch + ".net");
    const Section pre = find_section(eca, src, branch + ".net.pretrained");
    VitParams v;
    const std::string name = net.str("name", "");
    VitSize size{};
    bool have_builtin = builtin_vit(name, &size);
    if (!factory_vit(root, src, name, &size) && !pre && !have_builtin)
        fail("%s is '%s', which is not a known backbone (vitg, vitg_sp, vitl, vitb, vits)", net.where("name").c_str(),
             name.c_str());
    float mlp_ratio = 4.0f;
    if (pre) {  // the arguments the transformer itself was built with win over everything else
        size.embed_dim = pre.i("embed_dim");
        size.depth = pre.i("depth");
        size.heads = pre.i("num_heads");
        const std::string ffn = pre.str("ffn_layer", size.swiglu ? "swiglufused" : "mlp");
        if (ffn == "swiglufused" || ffn == "swiglu") size.swiglu = true;
        else if (ffn == "mlp") size.swiglu = false;
        else fail("%s is '%s'; only 'swiglufused' and 'mlp' are supported", pre.where("ffn_layer").c_str(), ffn.c_str());
        mlp_ratio = pre.num("mlp_ratio", 4.0f);
        v.patch = pre.i("patch_size", 14);
        const int img = pre.i("img_size", 518);
        if (img % v.patch != 0)
            fail("%s = %d is not a multiple of patch_size %d", pre.where("img_size").c_str(), img, v.patch);
        v.pos_grid = img / v.patch;
        v.interp_offset = pre.num("interpolate_offset", 0.1f);
        v.rope_base = pre.num("rope_freq", 100.0f);
        if (pre.i("num_register_tokens", 0) != 0)
            fail("%s = %d: register tokens are not supported", pre.where("num_register_tokens").c_str(),
                 pre.i("num_register_tokens", 0));
        if (pre.flag("interpolate_antialias", false))
            fail("%s = true is not supported", pre.where("interpolate_antialias").c_str());
    }
    v.embed_dim = size.embed_dim, v.depth = size.depth, v.heads = size.heads, v.swiglu = size.swiglu;
    v.ffn_hidden = v.swiglu ? swiglu_hidden(v.embed_dim, mlp_ratio) : int(float(v.embed_dim) * mlp_ratio);
    v.out_layers = net.four("out_layers");
    v.alt_start = net.i("alt_start", -1);
    v.qknorm_start = net.i("qknorm_start", -1);
    v.rope_start = net.i("rope_start", -1);
    v.cat_token = net.flag("cat_token", false);
    return v;
}

// DPT / DualDPT head arguments. `prompt` heads (pixel-scale) have scale/confidence outputs.
DptParams dpt_from(const Section& s) {
    DptParams d;
    d.present = true;
    d.dim_in = s.i("dim_in");
    d.features = s.i("features");
    d.out_channels = s.four("out_channels");
    d.uv_pos_embed = s.flag("pos_embed", s.cls == "DualDPT");
    d.prompt = s.flag("with_prompt_da", false);
    d.prompt_channels = d.prompt ? s.i("channel_prompt_da", 9) : 0;
    // output_dim counts the channels of the last conv: the confidence channel is extra when
    // predict_conf is set (DualDPT's output_dim 2 already includes it).
    d.output_dim = s.i("output_dim") + (s.flag("predict_conf", false) ? 1 : 0);
    if (s.cls == "DualDPT") {
        d.token_norm = true;  // DualDPT always normalises tokens; it has no norm_type argument
    } else {
        const std::string norm = s.str("norm_type", "idt");
        if (norm != "layer" && norm != "idt")
            fail("%s is '%s'; only 'layer' and 'idt' are supported", s.where("norm_type").c_str(), norm.c_str());
        d.token_norm = norm == "layer";
        d.sky_head = s.flag("use_sky_head", false) && !d.prompt;  // the prompt head replaces the sky branch
    }
    if (s.i("down_ratio", 1) != 1) fail("%s = %d: only 1 is supported", s.where("down_ratio").c_str(), s.i("down_ratio", 1));
    return d;
}

const json* object_at(const json& j, const char* key) {
    return j.contains(key) && j[key].is_object() ? &j[key] : nullptr;
}

void preprocessing_from(const json& root, const std::string& src, PreprocParams& p) {
    auto number = [&](const json& o, const char* key, const char* where, float* out) {
        if (!o.contains(key)) return;
        if (!o[key].is_number()) fail("%s: %s.'%s' is %s, expected a number", src.c_str(), where, key, o[key].dump().c_str());
        *out = o[key].get<float>();
    };
    if (const json* rt = object_at(root, "runtime")) {  // the fixture's network image size
        float w = float(p.image_w), h = float(p.image_h);
        number(*rt, "W", "runtime", &w);
        number(*rt, "H", "runtime", &h);
        p.image_w = int(w), p.image_h = int(h);
        number(*rt, "dataset_min_depth", "runtime", &p.min_depth);
        number(*rt, "dataset_max_depth", "runtime", &p.max_depth);
    }
    if (const json* fi = object_at(root, "fixed_internals")) {
        number(*fi, "sky depth cap", "fixed_internals", &p.sky_cap);
        number(*fi, "sky threshold", "fixed_internals", &p.sky_threshold);
    }
}

} // namespace

ModelConfig config_from_json(const json& root, const std::string& src) {
    ModelConfig mc;
    if (!root.is_object()) fail("%s: expected a JSON object", src.c_str());
    if (root.contains("fixture") && root["fixture"].is_string()) mc.name = root["fixture"].get<std::string>();
    const json* eca = object_at(root, "effective_constructor_args");
    if (!eca) {
        if (root.contains("model_name") && root["model_name"].is_string()) {
            const std::string m = root["model_name"].get<std::string>();
            if (!is_preset(m))
                fail("%s: model_name '%s' is not a built-in preset; pass --preset or a config with "
                     "effective_constructor_args",
                     src.c_str(), m.c_str());
            mc.hp = preset_hparams(m);
            if (mc.name.empty()) mc.name = m;
            return mc;
        }
        fail("%s: neither 'effective_constructor_args' nor a preset 'model_name' found; pass --preset", src.c_str());
    }

    HParams& hp = mc.hp;
    hp.anyview = vit_from(root, *eca, src, "anyview");
    hp.metric = vit_from(root, *eca, src, "metric");

    const Section net = need_section(*eca, src, "anyview.net");
    if (net.flag("with_sp_depth", false)) {
        const std::string v = net.str("cross_attn_version", "v1");
        if (v != "v2") fail("%s is '%s'; only the v2 adapter is supported", net.where("cross_attn_version").c_str(), v.c_str());
        hp.adapter.present = true;
        hp.adapter.prompt_channels = net.i("channel_prompt_da", 8);
    }
    const Section mnet = need_section(*eca, src, "metric.net");
    if (mnet.flag("with_sp_depth", false))
        fail("%s = true: the metric branch has no adapter", mnet.where("with_sp_depth").c_str());

    hp.anyview_head = dpt_from(need_section(*eca, src, "anyview.head"));
    hp.metric_head = dpt_from(need_section(*eca, src, "metric.head"));
    if (Section ps = find_section(*eca, src, "anyview.pix_scale_head")) {
        hp.pixscale_head = dpt_from(ps);
        if (!hp.pixscale_head.prompt)
            fail("%s is false; the pixel-scale head is a prompt DPT", ps.where("with_prompt_da").c_str());
    }
    if (Section ce = find_section(*eca, src, "anyview.cam_enc")) {
        hp.cam_enc.present = true;
        hp.cam_enc.dim_out = ce.i("dim_out");
        hp.cam_enc.heads = ce.i("num_heads");
        hp.cam_enc.trunk_depth = ce.i("trunk_depth");
        hp.cam_enc.mlp_hidden = int(float(hp.cam_enc.dim_out) * ce.num("mlp_ratio", 4.0f));
        if (ce.i("dim_in", 9) != 9) fail("%s = %d; the pose encoding has 9 values", ce.where("dim_in").c_str(), ce.i("dim_in", 9));
    }
    if (Section cd = find_section(*eca, src, "anyview.cam_dec")) {
        hp.cam_dec.present = true;
        hp.cam_dec.dim_in = cd.i("dim_in");
    }
    preprocessing_from(root, src, hp.pre);
    if (mc.name.empty()) mc.name = hp.adapter.present ? "drivingdepth" : "da3-nested";
    return mc;
}

ModelConfig config_from_file(const std::string& path) {
    std::ifstream in(path);
    if (!in) fail("%s: cannot open", path.c_str());
    json j;
    try {
        j = json::parse(in);
    } catch (const json::exception& e) {
        fail("%s: not valid JSON: %s", path.c_str(), e.what());
    }
    return config_from_json(j, path);
}

} // namespace dd
