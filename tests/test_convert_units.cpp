// The converter's parts: SHA-256, the tensor-name table, the tensor inventory of the real
// presets (checked against the parameter counts of weights.md), config parsing, type rules and
// the hyper-parameter metadata round trip.
#include <doctest/doctest.h>

#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gguf_test_util.h"
#include "layout.h"
#include "model/hparams.h"
#include "model/tensor_names.h"
#include "presets.h"
#include "sha256.h"
#include "tensor/error.h"
#include "tensor/gguf.h"
#include "tensor/safetensors.h"
#include "model/tensor_inventory.h"
#include "test_util.h"
#include "type_rules.h"
#include "upstream_config.h"

using namespace dd;
using namespace ddtest;

namespace {

std::string fixture(const std::string& name, const std::string& file) {
    return data_dir() + "/" + name + "/" + file;
}

struct Count {
    int64_t params = 0, tensors = 0;
};

std::map<std::string, Count> count_by_part(const std::vector<TensorSpec>& specs) {
    const char* parts[] = {"anyview.", "adapter.xmodal.", "adapter.xview.", "adapter.denc.", "anyview_head.",
                           "pixscale_head.", "cam_enc.", "cam_dec.", "metric.", "metric_head."};
    std::map<std::string, Count> r;
    for (const TensorSpec& s : specs) {
        for (const char* p : parts) {
            if (s.gguf.rfind(p, 0) == 0) {
                r[p].params += s.numel();
                r[p].tensors++;
                break;
            }
        }
        r["total"].params += s.numel();
        r["total"].tensors++;
    }
    return r;
}

} // namespace

TEST_CASE("sha256: FIPS 180-4 vectors, streamed in odd pieces and from a file") {
    CHECK(sha256_hex("", 0) == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    CHECK(sha256_hex("abc", 3) == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    const std::string two_blocks = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
    CHECK(sha256_hex(two_blocks.data(), two_blocks.size()) ==
          "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    const std::string million(1000000, 'a');
    const char* million_hash = "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0";
    CHECK(sha256_hex(million.data(), million.size()) == million_hash);
    Sha256 s;
    for (size_t i = 0, step = 1; i < million.size(); i += step, step = step * 7 % 1000 + 1)
        s.update(million.data() + i, std::min(step, million.size() - i));
    CHECK(s.hex_digest() == million_hash);
    TempDir dir;
    write_bytes(dir.file("a"), std::vector<uint8_t>(million.begin(), million.end()));
    CHECK(sha256_file(dir.file("a")) == million_hash);
    CHECK_THROWS_WITH(sha256_file(dir.file("none")), (dir.file("none") + ": cannot open: No such file or directory").c_str());
}

TEST_CASE("tensor names: the documented scheme, both directions") {
    struct Case {
        const char* upstream;
        const char* gguf;
    };
    const Case cases[] = {
        {"da3.backbone.pretrained.cls_token", "anyview.cls_token"},
        {"da3.backbone.pretrained.blocks.39.attn.q_norm.weight", "anyview.blk.39.attn.q_norm.weight"},
        {"da3.backbone.pretrained.cross_attn_blocks_v2.0.attn.kv.weight", "adapter.xmodal.attn.kv.weight"},
        {"da3.backbone.pretrained.cross_attn_blocks_v2.1.attn.kv_proj.bias", "adapter.xview.attn.kv_proj.bias"},
        {"da3.backbone.pretrained.depth_encoder.6.proj.weight", "adapter.denc.6.proj.weight"},
        {"da3_metric.backbone.pretrained.blocks.23.mlp.fc2.bias", "metric.blk.23.mlp.fc2.bias"},
        {"da3_metric.backbone.pretrained.norm.weight", "metric.norm.weight"},
        {"da3.head.projects.3.weight", "anyview_head.projects.3.weight"},
        {"da3.head.scratch.refinenet4.resConfUnit2.conv1.weight", "anyview_head.ref4.rcu2.conv1.weight"},
        {"da3_metric.head.scratch.sky_output_conv2.2.bias", "metric_head.sky_output_conv2.2.bias"},
        {"da3.pix_scale_head.scratch.refinenet2.resConfUnit_depth.4.weight", "pixscale_head.ref2.rcu_depth.4.weight"},
        {"da3.pix_scale_head.scratch.scale_coff", "pixscale_head.scale_coff"},
        {"da3.pix_scale_head.norm.bias", "pixscale_head.norm.bias"},
        {"da3.cam_enc.trunk.3.ls2.gamma", "cam_enc.trunk.3.ls2.gamma"},
        {"da3.cam_dec.fc_fov.0.weight", "cam_dec.fc_fov.0.weight"},
    };
    for (const Case& c : cases) {
        CAPTURE(c.upstream);
        MappedName m = map_upstream_name(c.upstream);
        CHECK(m.status == NameStatus::Mapped);
        CHECK(m.gguf == c.gguf);
        CHECK(upstream_name(c.gguf) == c.upstream);
    }
    CHECK(map_upstream_name("da3.gs_head.scratch.output_conv2.0.weight").status == NameStatus::Skipped);
    CHECK(map_upstream_name("da3.head.scratch.refinenet1_aux.out_conv.weight").status == NameStatus::Skipped);
    CHECK(map_upstream_name("da3.head.scratch.output_conv2_aux.3.5.bias").status == NameStatus::Skipped);
    CHECK(map_upstream_name("da3.gs_adapter.x").status == NameStatus::Unknown);
    CHECK(map_upstream_name("optimizer.state").status == NameStatus::Unknown);
    CHECK(upstream_name("nothing.of.ours") == "");
    CHECK(strip_model_prefix("model.da3.head.norm.weight") == "da3.head.norm.weight");
    CHECK(strip_model_prefix("da3.head.norm.weight") == "da3.head.norm.weight");
    CHECK(strip_model_prefix("xmodel.da3") == "xmodel.da3");

    // Every key of both fixtures maps (or is skipped), round-trips and fits GGUF's 63 bytes.
    for (const char* fx : {"drivingdepth-tiny", "da3-nested-tiny"}) {
        auto f = SafetensorsFile::open(fixture(fx, "model.safetensors"));
        size_t skipped = 0;
        for (const std::string& k : f->names()) {
            CAPTURE(k);
            MappedName m = map_upstream_name(k);
            REQUIRE(m.status != NameStatus::Unknown);
            if (m.status == NameStatus::Skipped) {
                skipped++;
                continue;
            }
            CHECK(m.gguf.size() <= kGgufMaxNameBytes);
            CHECK(upstream_name(m.gguf) == k);
        }
        CHECK(skipped == (std::string(fx) == "da3-nested-tiny" ? 100u : 0u));
    }
}

TEST_CASE("inventory: the real presets have exactly the parameter counts of weights.md") {
    std::vector<TensorSpec> dd = model_tensors(preset_hparams("drivingdepth-giant-large"));
    auto c = count_by_part(dd);
    CHECK(c["anyview."].params == 1136489216);
    CHECK(c["anyview."].tensors == 675);
    CHECK(c["adapter.xmodal."].params == 28339968);
    CHECK(c["adapter.xmodal."].tensors == 22);
    CHECK(c["adapter.xview."].params == 28336896);
    CHECK(c["adapter.xview."].tensors == 20);
    CHECK(c["adapter.denc."].params == 77445568);
    CHECK(c["adapter.denc."].tensors == 8);
    CHECK(c["cam_enc."].params == 114533376);
    CHECK(c["cam_enc."].tensors == 64);
    CHECK(c["anyview_head."].params == 35540194);
    CHECK(c["anyview_head."].tensors == 62);
    CHECK(c["pixscale_head."].params == 40321283);
    CHECK(c["pixscale_head."].tensors == 89);
    CHECK(c["metric."].params == 304367616);
    CHECK(c["metric."].tensors == 342);
    CHECK(c["metric_head."].params == 29803778);
    CHECK(c["metric_head."].tensors == 64);
    CHECK(c.count("cam_dec.") == 0);
    CHECK(c["total"].params == 1795177895);
    CHECK(c["total"].tensors == 1346);

    // The official nested model without the parts no inference path reads (gs_head, aux).
    auto o = count_by_part(model_tensors(preset_hparams("da3nested-giant-large")));
    CHECK(o["cam_dec."].params == 18908169);
    CHECK(o["cam_dec."].tensors == 10);
    CHECK(o.count("adapter.xmodal.") == 0);
    CHECK(o.count("pixscale_head.") == 0);
    CHECK(o["total"].params == 1689845711 - 14574876 - 35628486);
    CHECK(o["total"].tensors == 675 + 64 + 10 + 62 + 342 + 64);

    for (const TensorSpec& s : dd) CHECK(s.gguf.size() <= kGgufMaxNameBytes);
    CHECK_THROWS_WITH(preset_hparams("vitg"),
                      "unknown preset 'vitg' (known: da3nested-giant-large, drivingdepth-giant-large)");
}

TEST_CASE("inventory: GGUF layout of each kind") {
    CHECK(gguf_ne(TensorKind::Linear, {72, 24}) == std::vector<int64_t>{24, 72});
    CHECK(gguf_ne(TensorKind::Conv, {16, 8, 3, 3}) == std::vector<int64_t>{3, 3, 8, 16});
    CHECK(gguf_ne(TensorKind::ConvTranspose, {256, 128, 4, 4}) == std::vector<int64_t>{256, 4, 4, 128});
    CHECK(gguf_ne(TensorKind::Scalar, {}) == std::vector<int64_t>{1});
    CHECK(gguf_ne(TensorKind::Bias, {1}) == std::vector<int64_t>{1});
    CHECK(gguf_ne(TensorKind::Embedding, {1, 1, 24}) == std::vector<int64_t>{24});
    CHECK(gguf_ne(TensorKind::Embedding, {1, 2, 24}) == std::vector<int64_t>{24, 2});
    CHECK(gguf_ne(TensorKind::Embedding, {1, 1370, 24}) == std::vector<int64_t>{24, 1370});
    // ConvTranspose (in=2, out=3, k=2): GGUF row (co*k + a)*k + b holds W[:, co, a, b]
    std::vector<float> w(2 * 3 * 2 * 2);
    for (size_t i = 0; i < w.size(); i++) w[i] = float(i);
    std::vector<float> t = transpose_conv_t(w.data(), 2, 3, 2);
    for (int ci = 0; ci < 2; ci++)
        for (int co = 0; co < 3; co++)
            for (int a = 0; a < 2; a++)
                for (int b = 0; b < 2; b++)
                    CHECK(t[((co * 2 + a) * 2 + b) * 2 + ci] == w[((ci * 3 + co) * 2 + a) * 2 + b]);
}

TEST_CASE("config: drivingdepth-tiny hyper-parameters from effective_constructor_args") {
    ModelConfig mc = config_from_file(fixture("drivingdepth-tiny", "config.json"));
    const HParams& hp = mc.hp;
    CHECK(mc.name == "drivingdepth-tiny");
    CHECK(hp.anyview.embed_dim == 24);
    CHECK(hp.anyview.depth == 10);
    CHECK(hp.anyview.heads == 2);
    CHECK(hp.anyview.head_dim() == 12);
    CHECK(hp.anyview.swiglu);
    CHECK(hp.anyview.ffn_hidden == 64);
    CHECK(hp.anyview.patch == 14);
    CHECK(hp.anyview.pos_grid == 37);
    CHECK(hp.anyview.interp_offset == doctest::Approx(0.1));
    CHECK(hp.anyview.alt_start == 3);
    CHECK(hp.anyview.qknorm_start == 3);
    CHECK(hp.anyview.rope_start == 3);
    CHECK(hp.anyview.rope_base == 100.0f);
    CHECK(hp.anyview.cat_token);
    CHECK(hp.anyview.out_layers == std::array<int, 4>{3, 5, 7, 9});
    CHECK(hp.metric.embed_dim == 36);
    CHECK(hp.metric.depth == 6);
    CHECK(hp.metric.heads == 3);
    CHECK(!hp.metric.swiglu);
    CHECK(hp.metric.ffn_hidden == 144);
    CHECK(hp.metric.alt_start == -1);
    CHECK(!hp.metric.cat_token);
    CHECK(hp.metric.out_layers == std::array<int, 4>{1, 2, 4, 5});
    CHECK(hp.cam_enc.present);
    CHECK(hp.cam_enc.dim_out == 24);
    CHECK(hp.cam_enc.heads == 2);
    CHECK(hp.cam_enc.trunk_depth == 4);
    CHECK(hp.cam_enc.mlp_hidden == 96);
    CHECK(!hp.cam_dec.present);
    CHECK(hp.anyview_head.present);
    CHECK(hp.anyview_head.dim_in == 48);
    CHECK(hp.anyview_head.features == 16);
    CHECK(hp.anyview_head.output_dim == 2);
    CHECK(hp.anyview_head.out_channels == std::array<int, 4>{8, 16, 32, 32});
    CHECK(hp.anyview_head.token_norm);
    CHECK(hp.anyview_head.uv_pos_embed);
    CHECK(!hp.anyview_head.sky_head);
    CHECK(hp.pixscale_head.present);
    CHECK(hp.pixscale_head.prompt);
    CHECK(hp.pixscale_head.prompt_channels == 9);
    CHECK(hp.pixscale_head.output_dim == 2);
    CHECK(hp.pixscale_head.token_norm);
    CHECK(!hp.pixscale_head.uv_pos_embed);
    CHECK(!hp.pixscale_head.sky_head);
    CHECK(hp.metric_head.dim_in == 36);
    CHECK(hp.metric_head.out_channels == std::array<int, 4>{8, 16, 24, 24});
    CHECK(hp.metric_head.sky_head);
    CHECK(!hp.metric_head.token_norm);
    CHECK(hp.metric_head.output_dim == 1);
    CHECK(hp.adapter.present);
    CHECK(hp.adapter.prompt_channels == 8);
    CHECK(hp.pre.image_w == 70);
    CHECK(hp.pre.image_h == 42);
    CHECK(hp.pre.sky_cap == 400.0f);
    CHECK(hp.pre.sky_threshold == doctest::Approx(0.3));
    CHECK(hp.has_drivingdepth());
    validate_hparams(hp, "tiny");
}

TEST_CASE("config: da3-nested-tiny is DA3 nested with a camera decoder and sky cap 200") {
    ModelConfig mc = config_from_file(fixture("da3-nested-tiny", "config.json"));
    CHECK(mc.name == "da3-nested-tiny");
    CHECK(!mc.hp.adapter.present);
    CHECK(!mc.hp.pixscale_head.present);
    CHECK(mc.hp.cam_dec.present);
    CHECK(mc.hp.cam_dec.dim_in == 48);
    CHECK(mc.hp.anyview.embed_dim == 24);  // from tiny_vit_factories: no .pretrained section here
    CHECK(mc.hp.anyview.depth == 10);
    CHECK(mc.hp.anyview.swiglu);
    CHECK(mc.hp.metric.embed_dim == 36);
    CHECK(!mc.hp.metric.swiglu);
    CHECK(mc.hp.pre.sky_cap == 200.0f);
    CHECK(!mc.hp.has_drivingdepth());
}

TEST_CASE("config: drivingdepth-medium (real head sizes; only its config.json is in the repo)") {
    const std::string p = ddtest::data_dir() + "/drivingdepth-medium/config.json";
    HParams hp = config_from_file(p).hp;
    CHECK(hp.anyview.embed_dim == 192);
    CHECK(hp.anyview.heads == 3);
    CHECK(hp.anyview.head_dim() == 64);
    CHECK(hp.anyview.ffn_hidden == 512);
    CHECK(hp.anyview.out_layers == std::array<int, 4>{1, 3, 5, 7});
    CHECK(hp.metric.head_dim() == 64);
    CHECK(hp.cam_enc.dim_out / hp.cam_enc.heads == 96);
    CHECK(hp.pixscale_head.dim_in == 384);
    CHECK(hp.metric_head.out_channels == std::array<int, 4>{32, 64, 96, 96});
    validate_hparams(hp, p);
}

TEST_CASE("config: a preset model_name, and faults naming the file and field") {
    ModelConfig mc = config_from_json(nlohmann::json::parse(R"({"model_name": "da3nested-giant-large"})"), "hf.json");
    CHECK(mc.hp.anyview.embed_dim == 1536);
    CHECK(mc.name == "da3nested-giant-large");
    CHECK_THROWS_WITH(config_from_json(nlohmann::json::parse(R"({"model_name": "da3-large"})"), "hf.json"),
                      "hf.json: model_name 'da3-large' is not a built-in preset; pass --preset or a config with "
                      "effective_constructor_args");
    nlohmann::json j;
    std::ifstream(fixture("drivingdepth-tiny", "config.json")) >> j;
    nlohmann::json bad = j;
    bad["effective_constructor_args"]["anyview.head (DualDPT)"].erase("features");
    CHECK_THROWS_WITH(config_from_json(bad, "c.json"),
                      "c.json: effective_constructor_args['anyview.head (DualDPT)'].features is missing");
    bad = j;
    bad["effective_constructor_args"]["anyview.net (DinoV2)"]["out_layers"] = {3, 5, 7};
    CHECK_THROWS_WITH(config_from_json(bad, "c.json"),
                      "c.json: effective_constructor_args['anyview.net (DinoV2)'].out_layers is [3,5,7], expected 4 "
                      "integers");
    bad = j;
    bad["effective_constructor_args"]["anyview.net (DinoV2)"]["cross_attn_version"] = "v1";
    CHECK_THROWS_WITH(config_from_json(bad, "c.json"),
                      "c.json: effective_constructor_args['anyview.net (DinoV2)'].cross_attn_version is 'v1'; only the "
                      "v2 adapter is supported");
    CHECK_THROWS_WITH(config_from_file("no/such.json"), "no/such.json: cannot open");
}

TEST_CASE("type rules: what stays f32, what falls back to f16, --keep") {
    const std::vector<KeepRule> none;
    auto ty = [&](const std::string& n, std::vector<int64_t> ne, DType t, const std::vector<KeepRule>& k) {
        return choose_type(n, ne, t, k);
    };
    CHECK(ty("anyview.blk.0.attn.qkv.weight", {1536, 4608}, DType::Q4_0, none).type == DType::Q4_0);
    CHECK(ty("anyview.blk.0.norm1.weight", {1536}, DType::Q4_0, none).type == DType::F32);
    CHECK(ty("anyview.blk.0.attn.qkv.bias", {4608}, DType::F16, none).type == DType::F32);
    CHECK(ty("pixscale_head.scale_coff", {1}, DType::Q8_0, none).reason == TypeReason::OneDim);
    CHECK(ty("anyview.pos_embed", {1536, 1370}, DType::Q8_0, none).reason == TypeReason::Embedding);
    CHECK(ty("anyview.camera_token", {1536, 2}, DType::BF16, none).type == DType::F32);
    CHECK(ty("anyview_head.output_conv2.2.weight", {1, 1, 32, 2}, DType::Q8_0, none).reason == TypeReason::Tiny);
    TypeChoice conv = ty("anyview_head.ref1.rcu1.conv1.weight", {3, 3, 256, 256}, DType::Q4_1, none);
    CHECK(conv.type == DType::F16);
    CHECK(conv.reason == TypeReason::BlockFallback);
    CHECK(ty("anyview_head.ref1.rcu1.conv1.weight", {3, 3, 256, 256}, DType::BF16, none).type == DType::BF16);
    CHECK(ty("anyview_head.resize_layers.0.weight", {256, 4, 4, 256}, DType::Q5_0, none).type == DType::Q5_0);
    CHECK(ty("cam_enc.pose_branch.fc1.weight", {9, 768}, DType::Q8_0, none).type == DType::F16);

    // K-quants: rows of whole 256-element super-blocks take them; other rows fall back as in
    // llama.cpp (q4_k -> q5_0, q5_k -> q5_1, q6_k -> q8_0), and to f16 when 32 does not fit either.
    CHECK(ty("anyview.blk.0.attn.qkv.weight", {1536, 4608}, DType::Q4_K, none).type == DType::Q4_K);
    CHECK(ty("metric.blk.0.mlp.fc2.weight", {4096, 1024}, DType::Q6_K, none).type == DType::Q6_K);
    const TypeChoice k4 = ty("adapter.proj.weight", {96, 256}, DType::Q4_K, none);
    CHECK(k4.type == DType::Q5_0);
    CHECK(k4.reason == TypeReason::SuperBlockFallback);
    CHECK(ty("adapter.proj.weight", {96, 256}, DType::Q5_K, none).type == DType::Q5_1);
    CHECK(ty("adapter.proj.weight", {96, 256}, DType::Q6_K, none).type == DType::Q8_0);
    const TypeChoice conv_k = ty("anyview_head.ref1.rcu1.conv1.weight", {3, 3, 256, 256}, DType::Q6_K, none);
    CHECK(conv_k.type == DType::F16);
    CHECK(conv_k.reason == TypeReason::BlockFallback);
    CHECK(ty("anyview.blk.0.norm1.weight", {1536}, DType::Q4_K, none).type == DType::F32);
    CHECK(parse_output_type("q4_k", "--type") == DType::Q4_K);
    CHECK(parse_output_type("q5_K", "--type") == DType::Q5_K);  // ggml's spelling

    std::vector<KeepRule> keeps{parse_keep_rule("anyview.blk.*=f16"), parse_keep_rule("*.attn.qkv.*=q8_0")};
    CHECK(keeps[0].pattern == "anyview.blk.*");
    CHECK(keeps[0].type == DType::F16);
    CHECK(ty("anyview.blk.3.mlp.w12.weight", {1536, 8192}, DType::Q4_0, keeps).type == DType::F16);
    TypeChoice last = ty("anyview.blk.3.attn.qkv.weight", {1536, 4608}, DType::Q4_0, keeps);
    CHECK(last.type == DType::Q8_0);  // the last matching --keep wins
    CHECK(last.reason == TypeReason::Keep);
    CHECK(ty("anyview.blk.3.norm1.weight", {1536}, DType::Q4_0, keeps).type == DType::F16);  // --keep beats 1-D
    CHECK(ty("metric.blk.3.mlp.fc1.weight", {1024, 4096}, DType::Q4_0, keeps).type == DType::Q4_0);
    CHECK(ty("anyview.blk.3.attn.qkv.weight", {24, 72}, DType::F32, keeps).type == DType::F16);  // q8_0 cannot fit 24

    CHECK_THROWS_WITH(parse_keep_rule("anyview.*"),
                      "--keep 'anyview.*': expected PATTERN=TYPE, e.g. 'anyview.blk.*.attn.*=f16'");
    CHECK_THROWS_WITH(parse_keep_rule("anyview.*=q3_k"),
                      "--keep 'anyview.*=q3_k': unknown output type 'q3_k' (expected one of "
                      "f32|f16|bf16|q8_0|q4_0|q4_1|q5_0|q5_1|q4_k|q5_k|q6_k)");
}

namespace {

std::unique_ptr<GgufFile> write_and_open(const TempDir& dir, const std::string& name, const HParams& hp) {
    GgufWriter w;
    write_hparams(w, hp);
    w.write(dir.file(name));
    return GgufFile::open(dir.file(name));
}

// A copy of `src`'s metadata with `key` removed (and `replace` run to add something instead).
std::unique_ptr<GgufFile> edited(const TempDir& dir, const GgufFile& src, const std::string& key,
                                 const std::function<void(GgufWriter&)>& replace) {
    GgufWriter w;
    for (const GgufKv& kv : src.kvs())
        if (kv.key != key) w.copy_kv(kv);
    if (replace) replace(w);
    const std::string p = dir.file("edited.gguf");
    w.write(p);
    return GgufFile::open(p);
}

} // namespace

TEST_CASE("hparams: every field survives GGUF metadata; bad values are refused by key") {
    TempDir dir;
    HParams hp = config_from_file(fixture("drivingdepth-tiny", "config.json")).hp;
    hp.converter_version = "test";
    hp.source_sha256 = "abc";
    auto f = write_and_open(dir, "a.gguf", hp);
    HParams back = read_hparams(*f);
    CHECK(f->get_str("general.architecture") == "drivingdepth");
    CHECK(back.anyview.embed_dim == 24);
    CHECK(back.anyview.out_layers == hp.anyview.out_layers);
    CHECK(back.anyview.interp_offset == hp.anyview.interp_offset);
    CHECK(back.metric.ffn_hidden == 144);
    CHECK(back.cam_enc.mlp_hidden == 96);
    CHECK(back.pixscale_head.prompt_channels == 9);
    CHECK(back.metric_head.sky_head);
    CHECK(back.adapter.present);
    CHECK(!back.cam_dec.present);
    CHECK(back.pre.mean == hp.pre.mean);
    CHECK(back.pre.std == hp.pre.std);
    CHECK(back.pre.image_w == 70);
    CHECK(back.source_sha256 == "abc");
    CHECK(f->get_i32("drivingdepth.anyview.heads") == 2);
    CHECK(f->get_bool("drivingdepth.cam_dec.present") == false);
    CHECK(f->get_arr_i32("drivingdepth.metric_head.out_channels") == std::vector<int32_t>{8, 16, 24, 24});
    // Written again from what was read, the metadata is byte-identical: nothing is lost.
    auto g = write_and_open(dir, "b.gguf", back);
    CHECK(read_bytes(dir.file("a.gguf")) == read_bytes(dir.file("b.gguf")));

    const std::string p = dir.file("edited.gguf");
    CHECK_THROWS_WITH(read_hparams(*edited(dir, *f, "drivingdepth.anyview.heads", nullptr)),
                      (p + ": metadata key 'drivingdepth.anyview.heads' is missing").c_str());
    CHECK_THROWS_WITH(read_hparams(*edited(dir, *f, "drivingdepth.anyview.heads",
                                           [](GgufWriter& w) { w.set_i32("drivingdepth.anyview.heads", 5); })),
                      (p + ": metadata key 'drivingdepth.anyview.heads' = 5 does not divide "
                           "drivingdepth.anyview.embed_dim = 24")
                          .c_str());
    CHECK_THROWS_WITH(read_hparams(*edited(dir, *f, "drivingdepth.anyview.out_layers",
                                           [](GgufWriter& w) {
                                               w.set_arr_i32("drivingdepth.anyview.out_layers", {3, 5, 7, 10});
                                           })),
                      (p + ": metadata key 'drivingdepth.anyview.out_layers' [3] = 10 is outside the 10 blocks [0, 10)")
                          .c_str());
    CHECK_THROWS_WITH(read_hparams(*edited(dir, *f, "drivingdepth.metric.alt_start",
                                           [](GgufWriter& w) { w.set_i32("drivingdepth.metric.alt_start", 6); })),
                      (p + ": metadata key 'drivingdepth.metric.alt_start' = 6 must be -1 (off) or a block index in "
                           "[0, 6)")
                          .c_str());
    CHECK_THROWS_WITH(read_hparams(*edited(dir, *f, "drivingdepth.pixscale_head.present",
                                           [](GgufWriter& w) { w.set_bool("drivingdepth.pixscale_head.present", false); })),
                      (p + ": metadata key 'drivingdepth.adapter.present' = true but "
                           "drivingdepth.pixscale_head.present = false: the adapter and the pixel-scale head come "
                           "together")
                          .c_str());
    CHECK_THROWS_WITH(read_hparams(*edited(dir, *f, "drivingdepth.anyview.embed_dim",
                                           [](GgufWriter& w) { w.set_f32("drivingdepth.anyview.embed_dim", 24.0f); })),
                      (p + ": metadata key 'drivingdepth.anyview.embed_dim' has type float32, expected int32").c_str());
    CHECK_THROWS_WITH(read_hparams(*edited(dir, *f, "general.architecture",
                                           [](GgufWriter& w) { w.set_str("general.architecture", "llama"); })),
                      (p + ": metadata key 'general.architecture' = 'llama', expected 'drivingdepth'").c_str());
    // An absent optional part needs none of its fields.
    auto no_dec = edited(dir, *f, "drivingdepth.cam_dec.dim_in", nullptr);
    CHECK(!read_hparams(*no_dec).cam_dec.present);

    HParams bad = hp;
    bad.anyview.heads = 5;
    GgufWriter w;
    CHECK_THROWS_WITH(write_hparams(w, bad), "hyper-parameters to write: metadata key 'drivingdepth.anyview.heads' = 5 "
                                             "does not divide drivingdepth.anyview.embed_dim = 24");
}
