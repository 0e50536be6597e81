#include "model/tensor_names.h"

#include <cctype>

namespace dd {

namespace {

struct Prefix {
    const char* upstream;
    const char* gguf;
    bool head;  // a DPT-family head: its upstream keys carry "scratch." after the prefix
};

// Most specific first: the first prefix that matches wins (in both directions).
const Prefix kPrefixes[] = {
    {"da3.backbone.pretrained.blocks.", "anyview.blk.", false},
    {"da3.backbone.pretrained.cross_attn_blocks_v2.0.", "adapter.xmodal.", false},
    {"da3.backbone.pretrained.cross_attn_blocks_v2.1.", "adapter.xview.", false},
    {"da3.backbone.pretrained.depth_encoder.", "adapter.denc.", false},
    {"da3.backbone.pretrained.", "anyview.", false},
    {"da3_metric.backbone.pretrained.blocks.", "metric.blk.", false},
    {"da3_metric.backbone.pretrained.", "metric.", false},
    {"da3.head.", "anyview_head.", true},
    {"da3_metric.head.", "metric_head.", true},
    {"da3.pix_scale_head.", "pixscale_head.", true},
    {"da3.cam_enc.", "cam_enc.", false},
    {"da3.cam_dec.", "cam_dec.", false},
};

bool starts_with(const std::string& s, const std::string& p) { return s.compare(0, p.size(), p) == 0; }

void replace_all(std::string& s, const std::string& from, const std::string& to) {
    for (size_t pos = s.find(from); pos != std::string::npos; pos = s.find(from, pos + to.size()))
        s.replace(pos, from.size(), to);
}

// The DA3 official-only parts that no DrivingDepth or DA3-nested inference path reads.
bool is_official_only(const std::string& key) {
    return starts_with(key, "da3.gs_head.") || (starts_with(key, "da3.head.") && key.find("_aux") != std::string::npos);
}

} // namespace

std::string strip_model_prefix(const std::string& key) {
    if (!starts_with(key, "model.")) return key;
    std::string r = key;
    replace_all(r, "model.", "");  // upstream: str.replace("model.", "")
    return r;
}

MappedName map_upstream_name(const std::string& key) {
    if (is_official_only(key)) return {NameStatus::Skipped, ""};
    for (const Prefix& p : kPrefixes) {
        if (!starts_with(key, p.upstream)) continue;
        std::string rest = key.substr(std::string(p.upstream).size());
        replace_all(rest, "scratch.", "");
        replace_all(rest, "refinenet", "ref");
        replace_all(rest, "resConfUnit", "rcu");
        return {NameStatus::Mapped, p.gguf + rest};
    }
    return {NameStatus::Unknown, ""};
}

std::string upstream_name(const std::string& gguf) {
    for (const Prefix& p : kPrefixes) {
        if (!starts_with(gguf, p.gguf)) continue;
        std::string rest = gguf.substr(std::string(p.gguf).size());
        std::string out;
        // "ref<digit>" -> "refinenet<digit>", "rcu" -> "resConfUnit"
        for (size_t i = 0; i < rest.size();) {
            if (rest.compare(i, 3, "ref") == 0 && i + 3 < rest.size() && std::isdigit((unsigned char)rest[i + 3])) {
                out += "refinenet";
                i += 3;
            } else if (rest.compare(i, 3, "rcu") == 0) {
                out += "resConfUnit";
                i += 3;
            } else {
                out += rest[i++];
            }
        }
        if (p.head && !starts_with(out, "norm.") && !starts_with(out, "projects.") && !starts_with(out, "resize_layers."))
            out = "scratch." + out;
        return p.upstream + out;
    }
    return "";
}

} // namespace dd
