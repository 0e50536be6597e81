// Every hyper-parameter of the DrivingDepth / DA3-nested networks. The converter fills this
// from an upstream config (or a preset) and writes it as GGUF metadata; the runtime reads it
// back from the GGUF file only, so one code path runs the tiny fixtures and the real models.
// GGUF keys: "drivingdepth.<section>.<field>", e.g. drivingdepth.anyview.embed_dim
// (full list in gguf-weights/README.md).
#pragma once
#include <array>
#include <string>

namespace dd {

class GgufFile;
class GgufWriter;

struct VitParams {
    int embed_dim = 0, depth = 0, heads = 0;
    bool swiglu = false;       // ffn: SwiGLU (w12/w3, ViT-G) or GELU MLP (fc1/fc2, ViT-L)
    int ffn_hidden = 0;        // SwiGLU: (int(4·D·2/3) + 7) / 8 · 8; MLP: 4·D
    int patch = 14;
    int pos_grid = 37;         // pos_embed grid side (img_size 518 / 14)
    float interp_offset = 0.1f;
    int alt_start = -1, qknorm_start = -1, rope_start = -1;  // -1: off
    float rope_base = 100.0f;
    bool cat_token = false;    // out-layer features = [local_x, norm(x)]
    std::array<int, 4> out_layers{};
    float block_eps = 1e-6f, final_eps = 1e-5f;
    int head_dim() const { return heads ? embed_dim / heads : 0; }
};

struct CamEncParams {
    bool present = false;
    int dim_out = 0, heads = 0, trunk_depth = 0, mlp_hidden = 0;  // pose MLP: 9 → dim_out/2 → dim_out
};

struct CamDecParams {  // official DA3 only (camera decoder from the last camera token)
    bool present = false;
    int dim_in = 0;
};

struct DptParams {
    bool present = false;
    int dim_in = 0, features = 0, output_dim = 0;
    std::array<int, 4> out_channels{};
    bool token_norm = false;     // LayerNorm(dim_in) before projects ("layer" vs "idt")
    bool uv_pos_embed = false;   // DualDPT UV sin/cos embedding (×0.1, twice)
    bool sky_head = false;       // metric DPT: sky_output_conv2
    bool prompt = false;         // pixel-scale head: prompt residual units + scale/conf output
    int prompt_channels = 0;     // 9 = 8 LiDAR levels + D_prior
};

struct AdapterParams {
    bool present = false;
    int prompt_channels = 8;
};

struct PreprocParams {
    int image_w = 504, image_h = 280;
    std::array<float, 3> mean{0.485f, 0.456f, 0.406f}, std{0.229f, 0.224f, 0.225f};
    float sky_threshold = 0.3f;
    float sky_cap = 400.0f;          // DA3 official nested mode uses 200
    float roe_lidar_min = 0.2f;      // ROE uses LiDAR > this
    float roe_truncation = 1.0f;
    int roe_resolution = 128;
    float min_depth = 0.1f, max_depth = 80.0f;  // LiDAR projection range
};

struct HParams {
    VitParams anyview, metric;
    CamEncParams cam_enc;
    CamDecParams cam_dec;
    DptParams anyview_head, metric_head, pixscale_head;
    AdapterParams adapter;
    PreprocParams pre;
    std::string converter_version, source_sha256;

    bool has_drivingdepth() const { return adapter.present && pixscale_head.present; }
};

// Metadata I/O (hparams_io.cpp). read_hparams throws dd::Error naming the file and key.
void write_hparams(GgufWriter& w, const HParams& hp);
HParams read_hparams(const GgufFile& f);
// The checks read_hparams applies (sizes, out_layers inside depth, parts that must agree);
// `source` names the origin (a file) in the message.
void validate_hparams(const HParams& hp, const std::string& source);

} // namespace dd
