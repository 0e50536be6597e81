#include "presets.h"

#include "tensor/error.h"

namespace dd {

namespace {

VitParams vit_giant() {
    VitParams v;
    v.embed_dim = 1536, v.depth = 40, v.heads = 24;
    v.swiglu = true, v.ffn_hidden = 4096;  // (int(6144 * 2 / 3) + 7) / 8 * 8
    v.alt_start = v.qknorm_start = v.rope_start = 13;
    v.cat_token = true;
    v.out_layers = {19, 27, 33, 39};
    return v;
}

VitParams vit_large() {
    VitParams v;
    v.embed_dim = 1024, v.depth = 24, v.heads = 16;
    v.swiglu = false, v.ffn_hidden = 4096;
    v.out_layers = {4, 11, 17, 23};
    return v;
}

DptParams dpt(int dim_in, int output_dim) {
    DptParams d;
    d.present = true;
    d.dim_in = dim_in, d.features = 256, d.output_dim = output_dim;
    d.out_channels = {256, 512, 1024, 1024};
    return d;
}

HParams da3_nested() {
    HParams hp;
    hp.anyview = vit_giant();
    hp.metric = vit_large();
    hp.cam_enc = {true, 1536, 16, 4, 6144};
    hp.cam_dec = {true, 3072};
    hp.anyview_head = dpt(3072, 2);  // DualDPT: depth + confidence
    hp.anyview_head.token_norm = true;
    hp.anyview_head.uv_pos_embed = true;
    hp.metric_head = dpt(1024, 1);
    hp.metric_head.sky_head = true;
    hp.pre.sky_cap = 200.0f;
    return hp;
}

HParams drivingdepth() {
    HParams hp = da3_nested();
    hp.cam_dec = CamDecParams{};  // DrivingDepth removed the camera decoder
    hp.adapter = {true, 8};
    hp.pixscale_head = dpt(3072, 2);  // scale + confidence
    hp.pixscale_head.token_norm = true;
    hp.pixscale_head.prompt = true;
    hp.pixscale_head.prompt_channels = 9;  // 8 LiDAR prompt levels + D_prior
    hp.pre.sky_cap = 400.0f;
    return hp;
}

} // namespace

std::vector<std::string> preset_names() { return {"da3nested-giant-large", "drivingdepth-giant-large"}; }

bool is_preset(const std::string& name) {
    for (const std::string& p : preset_names())
        if (p == name) return true;
    return false;
}

HParams preset_hparams(const std::string& name) {
    if (name == "da3nested-giant-large") return da3_nested();
    if (name == "drivingdepth-giant-large") return drivingdepth();
    std::string list;
    for (const std::string& p : preset_names()) list += (list.empty() ? "" : ", ") + p;
    fail("unknown preset '%s' (known: %s)", name.c_str(), list.c_str());
}

} // namespace dd
