// dd-convert and dd-quantize end to end: both fixtures convert with zero missing or unexpected
// tensors and every GGUF tensor equals its source after the documented layout transform;
// broken checkpoints fail with exact messages and leave no output; merges, quantized types,
// random full-shape models, the command-line tools and the Python gguf reader.
#include <doctest/doctest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "convert.h"
#include "gguf_test_util.h"
#include "layout.h"
#include "model/hparams.h"
#include "model/tensor_names.h"
#include "requantize.h"
#include "safetensors_test_util.h"
#include "sha256.h"
#include "tensor/error.h"
#include "tensor/gguf.h"
#include "tensor/quant.h"
#include "tensor/safetensors.h"
#include "model/tensor_inventory.h"
#include "test_util.h"

using namespace dd;
using namespace ddtest;

namespace {

std::string fixture(const std::string& name, const std::string& file) {
    return data_dir() + "/" + name + "/" + file;
}

bool exists(const std::string& p) { return std::filesystem::exists(p); }

ConvertReport convert_quiet(ConvertOptions o) {
    o.log = nullptr;
    return convert_model(o);
}

ConvertOptions options(const std::string& input, const std::string& config, const std::string& out) {
    ConvertOptions o;
    o.input = input;
    o.config = config;
    o.out = out;
    return o;
}

std::vector<float> gguf_floats(const GgufTensor& t) {
    std::vector<float> v(size_t(t.n_elements));
    dequantize_row(t.type, t.data, v.data(), t.n_elements);
    return v;
}

// The GGUF holds exactly the tensors its own hyper-parameters call for, each equal to the
// checkpoint tensor after the documented layout (ConvTranspose rows re-derived here from the
// formula, not from the converter's code). Returns the number of tensors compared.
size_t check_matches_checkpoint(const std::string& gguf_path, const std::string& st_path) {
    auto g = GgufFile::open(gguf_path);
    auto st = SafetensorsFile::open(st_path);
    HParams hp = read_hparams(*g);
    std::vector<TensorSpec> specs = model_tensors(hp);
    CHECK(g->tensors().size() == specs.size());
    size_t compared = 0;
    for (const TensorSpec& s : specs) {
        CAPTURE(s.gguf);
        const GgufTensor* t = g->find_tensor(s.gguf);
        REQUIRE(t != nullptr);
        CHECK(upstream_name(s.gguf) == s.key);
        const SafetensorsTensor& src = st->get(s.key);
        CHECK(src.shape == s.shape);
        std::vector<int64_t> ne(t->ne, t->ne + t->n_dims);
        CHECK(ne == gguf_ne(s.kind, s.shape));
        REQUIRE(t->type == DType::F32);
        std::vector<float> a = gguf_floats(*t), b = SafetensorsFile::to_floats(src);
        REQUIRE(a.size() == b.size());
        if (s.kind == TensorKind::ConvTranspose) {
            const int64_t ci_n = s.shape[0], co_n = s.shape[1], k = s.shape[2];
            for (int64_t ci = 0; ci < ci_n; ci++)
                for (int64_t co = 0; co < co_n; co++)
                    for (int64_t y = 0; y < k; y++)
                        for (int64_t x = 0; x < k; x++)
                            if (a[size_t(((co * k + y) * k + x) * ci_n + ci)] != b[size_t(((ci * co_n + co) * k + y) * k + x)])
                                FAIL("transposed kernel element differs");
        } else {
            CHECK(std::memcmp(a.data(), b.data(), a.size() * 4) == 0);
        }
        compared++;
    }
    return compared;
}

struct Run {
    int rc;
    std::string out;  // stdout + stderr
};

Run run(const std::string& cmd) {
    TempDir dir;
    const std::string log = dir.file("out.txt");
    int st = std::system((cmd + " > '" + log + "' 2>&1").c_str());
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, ss.str()};
}

// The tool's path if it has been built, else "".
std::string built_tool(const char* name) {
    const std::string p = ddtest::tool(name);
    return exists(p) ? p : "";
}

std::string built_gguf(const char* name) {
    const char* d = std::getenv("DD_BUILD_DIR");
    return d ? std::string(d) + "/gguf/" + name : "";
}

// The drivingdepth-tiny checkpoint rebuilt with `edit` applied to its entries.
std::string rewritten(const TempDir& dir, const std::string& name, const std::function<void(std::vector<StEntry>&)>& edit) {
    auto f = SafetensorsFile::open(fixture("drivingdepth-tiny", "model.safetensors"));
    std::vector<StEntry> es = entries_of(*f);
    edit(es);
    const std::string p = dir.file(name);
    write_bytes(p, build_safetensors(es));
    return p;
}

// data_offsets of entry `i` in a file written by build_safetensors.
std::pair<size_t, size_t> offsets_of(const std::vector<StEntry>& es, size_t i) {
    size_t b = 0;
    for (size_t j = 0; j < i; j++) b += es[j].bytes.size();
    return {b, b + es[i].bytes.size()};
}

const char* kQkv0 = "da3.backbone.pretrained.blocks.0.attn.qkv.weight";

} // namespace

TEST_CASE("convert: drivingdepth-tiny converts with zero missing or unexpected tensors") {
    TempDir dir;
    const std::string model = fixture("drivingdepth-tiny", "model.safetensors");
    const std::string out = dir.file("dd.gguf");
    ConvertReport r = convert_quiet(options(model, fixture("drivingdepth-tiny", "config.json"), out));
    CHECK(r.tensors == 594);
    CHECK(r.skipped_official == 0);
    CHECK(r.notes.empty());
    CHECK(r.name == "drivingdepth-tiny");
    CHECK(r.hp.has_drivingdepth());
    CHECK(r.summary.total().params == 2131855);
    CHECK(r.summary.by_type().size() == 1);
    CHECK(check_matches_checkpoint(out, model) == 594);

    auto g = GgufFile::open(out);
    CHECK(g->get_str("general.architecture") == "drivingdepth");
    CHECK(g->get_str("general.name") == "drivingdepth-tiny");
    CHECK(g->get_str("drivingdepth.converter_version") == kConverterVersion);
    CHECK(g->get_str("drivingdepth.source_sha256") == sha256_file(model));
    CHECK(g->get_str("drivingdepth.file_type") == "f32");
    CHECK(read_hparams(*g).anyview.out_layers == std::array<int, 4>{3, 5, 7, 9});
    CHECK(!exists(out + ".tmp"));
}

TEST_CASE("convert: da3-nested-tiny skips the official-only aux branch and keeps the camera decoder") {
    TempDir dir;
    const std::string model = fixture("da3-nested-tiny", "model.safetensors");
    const std::string out = dir.file("da3.gguf");
    ConvertReport r = convert_quiet(options(model, "", out));  // config.json next to the model
    CHECK(r.tensors == 465);
    CHECK(r.skipped_official == 100);
    CHECK(r.hp.cam_dec.present);
    CHECK(!r.hp.has_drivingdepth());
    CHECK(check_matches_checkpoint(out, model) == 465);
    auto g = GgufFile::open(out);
    CHECK(g->find_tensor("cam_dec.fc_qvec.weight") != nullptr);
    CHECK(g->find_tensor("anyview_head.ref1_aux.out_conv.weight") == nullptr);
    CHECK(g->get_f32("drivingdepth.pre.sky_cap") == 200.0f);
}

TEST_CASE("convert: the build converted both fixtures") {
    const std::string dd = built_gguf("drivingdepth-tiny-f32.gguf"), da3 = built_gguf("da3-nested-tiny-f32.gguf");
    if (dd.empty()) {
        MESSAGE("skipped: DD_BUILD_DIR is not set (run through ctest)");
        return;
    }
    REQUIRE(exists(dd));
    REQUIRE(exists(da3));
    CHECK(check_matches_checkpoint(dd, fixture("drivingdepth-tiny", "model.safetensors")) == 594);
    CHECK(check_matches_checkpoint(da3, fixture("da3-nested-tiny", "model.safetensors")) == 465);
}

TEST_CASE("convert: broken checkpoints fail with exact messages and leave no output") {
    TempDir dir;
    const std::string cfg = fixture("drivingdepth-tiny", "config.json");
    const std::string out = dir.file("out.gguf");
    auto expect_error = [&](const std::string& input, const std::string& msg, const std::string& config) {
        CHECK_THROWS_WITH(convert_quiet(options(input, config, out)), msg.c_str());
        CHECK(!exists(out));
        CHECK(!exists(out + ".tmp"));
    };

    SUBCASE("truncated") {
        auto src = SafetensorsFile::open(fixture("drivingdepth-tiny", "model.safetensors"));
        std::vector<uint8_t> b = read_bytes(src->path());
        uint64_t hlen;
        std::memcpy(&hlen, b.data(), 8);
        b.resize(b.size() - 100);
        const std::string p = dir.file("cut.safetensors");
        write_bytes(p, b);
        const SafetensorsTensor& last = src->tensors().back();
        expect_error(p,
                     strfmt("%s: tensor '%s': data_offsets [%llu, %llu) run past the end of the %llu-byte data section "
                            "(file truncated?)",
                            p.c_str(), last.name.c_str(), (unsigned long long)last.offset,
                            (unsigned long long)(last.offset + last.nbytes),
                            (unsigned long long)(b.size() - 8 - hlen)),
                     cfg);
    }
    SUBCASE("mislabelled dtype") {
        size_t at = 0;
        std::vector<StEntry> seen;
        const std::string p = rewritten(dir, "f16.safetensors", [&](std::vector<StEntry>& es) {
            for (size_t i = 0; i < es.size(); i++)
                if (es[i].name == kQkv0) es[at = i].dtype = "F16";
            seen = es;
        });
        auto [b, e] = offsets_of(seen, at);
        expect_error(p,
                     strfmt("%s: tensor '%s': dtype F16 and shape (72, 24) need 3456 bytes but data_offsets [%zu, %zu) "
                            "hold 6912",
                            p.c_str(), kQkv0, b, e),
                     cfg);
    }
    SUBCASE("a NaN weight") {
        const std::string p = rewritten(dir, "nan.safetensors", [](std::vector<StEntry>& es) {
            for (StEntry& e : es)
                if (e.name == kQkv0) {
                    const float nan = NAN;
                    std::memcpy(e.bytes.data() + 5 * 4, &nan, 4);
                }
        });
        expect_error(p, strfmt("%s: tensor '%s': element 5 is nan; a weight must be a finite number (the file is damaged)",
                               p.c_str(), kQkv0),
                     cfg);
    }
    SUBCASE("qkv weight with the wrong number of rows for the config") {
        const std::string p = rewritten(dir, "rows.safetensors", [](std::vector<StEntry>& es) {
            for (StEntry& e : es)
                if (e.name == kQkv0) {
                    e.shape = {71, 24};
                    e.bytes.resize(71 * 24 * 4);
                }
        });
        expect_error(p,
                     strfmt("%s: tensor '%s' has shape (71, 24), but the hyper-parameters give (72, 24) "
                            "(drivingdepth.anyview.embed_dim = 24, drivingdepth.anyview.depth = 10; from %s)",
                            p.c_str(), kQkv0, cfg.c_str()),
                     cfg);
    }
    SUBCASE("config that disagrees with the tensors") {
        nlohmann::json j;
        std::ifstream(cfg) >> j;
        for (auto& e : j["effective_constructor_args"].items())
            if (e.key().rfind("anyview.net.pretrained", 0) == 0) e.value()["mlp_ratio"] = 2;
        const std::string c = dir.file("c.json");
        std::ofstream(c) << j.dump();
        const std::string model = fixture("drivingdepth-tiny", "model.safetensors");
        expect_error(model,
                     strfmt("%s: tensor 'da3.backbone.pretrained.blocks.0.mlp.w12.weight' has shape (128, 24), but "
                            "the hyper-parameters give (64, 24) (drivingdepth.anyview.embed_dim = 24, "
                            "drivingdepth.anyview.ffn_hidden = 32; from %s)",
                            model.c_str(), c.c_str()),
                     c);
    }
    SUBCASE("a tensor missing") {
        const std::string p = rewritten(dir, "miss.safetensors", [](std::vector<StEntry>& es) {
            for (size_t i = 0; i < es.size(); i++)
                if (es[i].name == "da3.backbone.pretrained.blocks.9.ls2.gamma") es.erase(es.begin() + long(i));
        });
        expect_error(p,
                     strfmt("%s: 1 tensor required by the hyper-parameters is missing: "
                            "'da3.backbone.pretrained.blocks.9.ls2.gamma' (drivingdepth.anyview.embed_dim = 24, "
                            "drivingdepth.anyview.depth = 10; from %s)",
                            p.c_str(), cfg.c_str()),
                     cfg);
    }
    SUBCASE("tensors the configuration does not know") {
        const std::string model = fixture("drivingdepth-tiny", "model.safetensors");
        const std::string da3cfg = fixture("da3-nested-tiny", "config.json");
        expect_error(model,
                     strfmt("%s: 139 tensors are not part of the model described by %s: "
                            "'da3.backbone.pretrained.cross_attn_blocks_v2.0.attn.k_norm.bias', "
                            "'da3.backbone.pretrained.cross_attn_blocks_v2.0.attn.k_norm.weight', "
                            "'da3.backbone.pretrained.cross_attn_blocks_v2.0.attn.kv.bias', ... (wrong --config or "
                            "--preset? --allow-unexpected skips them)",
                            model.c_str(), da3cfg.c_str()),
                     da3cfg);
        ConvertOptions o = options(model, da3cfg, out);
        o.allow_unexpected = true;
        ConvertReport r = convert_quiet(o);
        CHECK(r.skipped_unexpected == 139);
        CHECK(r.tensors == 465 - 10);  // and without the camera decoder, which this file lacks
        CHECK(r.notes == std::vector<std::string>{"the checkpoint has no camera decoder: leaving it out"});
    }
    SUBCASE("a PyTorch pickle") {
        const std::string p = dir.file("nuscenes.pth");
        write_bytes(p, {'P', 'K', 3, 4});
        try {
            convert_quiet(options(p, cfg, out));
            FAIL("a .pth was accepted");
        } catch (const Error& e) {
            const std::string m = e.what();
            CHECK(m.rfind(p + ": PyTorch pickle checkpoints are not read", 0) == 0);
            CHECK(m.find("python3 -c \"import torch, safetensors.torch as st; sd = torch.load('" + p +
                         "', map_location='cpu', weights_only=True); sd = sd.get('model_state_dict', sd);") !=
                  std::string::npos);
            CHECK(m.find("'" + dir.file("nuscenes.safetensors") + "')\"") != std::string::npos);
        }
        CHECK(!exists(out));
    }
}

TEST_CASE("convert: 'model.' prefixed keys and --merge (the last file wins)") {
    TempDir dir;
    const std::string cfg = fixture("drivingdepth-tiny", "config.json");
    auto src = SafetensorsFile::open(fixture("drivingdepth-tiny", "model.safetensors"));
    // An HF-style file: DA3 parts only, every key wrapped in "model.", and a DD-only file.
    std::vector<StEntry> da3, ddonly;
    for (StEntry& e : entries_of(*src)) {
        const std::string g = map_upstream_name(e.name).gguf;
        if (g.rfind("adapter.", 0) == 0 || g.rfind("pixscale_head.", 0) == 0) {
            ddonly.push_back(e);
        } else {
            e.name = "model." + e.name;
            da3.push_back(e);
        }
    }
    // The DD file also carries a changed cls_token, which must win over the first file's.
    std::vector<float> cls = src->to_floats("da3.backbone.pretrained.cls_token");
    for (float& x : cls) x *= 2;
    ddonly.push_back({"da3.backbone.pretrained.cls_token", "F32", {1, 1, 24}, f32_bytes(cls)});
    const std::string a = dir.file("hf.safetensors"), b = dir.file("dd.safetensors");
    write_bytes(a, build_safetensors(da3));
    write_bytes(b, build_safetensors(ddonly));

    ConvertReport alone = convert_quiet(options(a, cfg, dir.file("alone.gguf")));
    CHECK(!alone.hp.has_drivingdepth());
    CHECK(alone.tensors == 594 - 139);
    REQUIRE(alone.notes.size() == 1);
    CHECK(alone.notes[0] ==
          "the checkpoint has no adapter or pixel-scale head tensors: writing a plain DA3-nested model (S_pix = 1)");

    ConvertOptions o = options(a, cfg, dir.file("merged.gguf"));
    o.merges = {b};
    ConvertReport r = convert_quiet(o);
    CHECK(r.tensors == 594);
    CHECK(r.supplied == std::vector<size_t>{594 - 139 - 1, 140});
    auto g = GgufFile::open(dir.file("merged.gguf"));
    CHECK(gguf_floats(g->tensor("anyview.cls_token")) == cls);
    CHECK(g->get_str("drivingdepth.source_sha256") == sha256_file(a) + "," + sha256_file(b));
    auto plain = GgufFile::open(dir.file("alone.gguf"));
    const GgufTensor& x = g->tensor("adapter.xview.attn.kv_proj.weight");
    CHECK(gguf_floats(x) == src->to_floats("da3.backbone.pretrained.cross_attn_blocks_v2.1.attn.kv_proj.weight"));
    CHECK(gguf_floats(g->tensor("metric.blk.2.mlp.fc1.weight")) == gguf_floats(plain->tensor("metric.blk.2.mlp.fc1.weight")));

    // Within one file, "model.x" and "x" are the same parameter: refused.
    std::vector<StEntry> clash = entries_of(*src);
    clash.push_back(clash[0]);
    clash.back().name = "model." + clash.back().name;
    write_bytes(dir.file("clash.safetensors"), build_safetensors(clash));
    CHECK_THROWS_WITH(convert_quiet(options(dir.file("clash.safetensors"), cfg, dir.file("c.gguf"))),
                      (dir.file("clash.safetensors") + ": tensors 'da3.backbone.pretrained.cls_token' and "
                                                       "'model.da3.backbone.pretrained.cls_token' are the same parameter "
                                                       "'da3.backbone.pretrained.cls_token' once the 'model.' prefix is "
                                                       "removed")
                          .c_str());
}

TEST_CASE("convert: q8_0 output types, and dd-quantize gives the same bytes from the f32 file") {
    TempDir dir;
    const std::string model = fixture("drivingdepth-tiny", "model.safetensors");
    const std::string cfg = fixture("drivingdepth-tiny", "config.json");
    convert_quiet(options(model, cfg, dir.file("f32.gguf")));
    ConvertOptions o = options(model, cfg, dir.file("q8.gguf"));
    o.type = DType::Q8_0;
    ConvertReport r = convert_quiet(o);
    auto q = GgufFile::open(dir.file("q8.gguf"));
    auto type_of = [&](const std::string& n) { return q->tensor(n).type; };
    CHECK(type_of("anyview.blk.0.mlp.w3.weight") == DType::Q8_0);     // rows of 64
    CHECK(type_of("cam_enc.trunk.0.mlp.fc2.weight") == DType::Q8_0);  // rows of 96
    CHECK(type_of("anyview.blk.0.attn.qkv.weight") == DType::F16);    // rows of 24: no whole block
    CHECK(type_of("metric.blk.0.mlp.fc2.weight") == DType::F16);      // rows of 144
    CHECK(type_of("anyview_head.ref1.rcu1.conv1.weight") == DType::F16);  // conv: rows of kw = 3
    CHECK(type_of("anyview.pos_embed") == DType::F32);
    CHECK(type_of("anyview.blk.0.norm1.weight") == DType::F32);
    CHECK(type_of("anyview.blk.0.ls1.gamma") == DType::F32);
    CHECK(type_of("pixscale_head.scale_coff") == DType::F32);
    CHECK(type_of("anyview_head.output_conv2.2.weight") == DType::F32);  // 64 elements: tiny
    CHECK(q->get_str("drivingdepth.file_type") == "q8_0");
    CHECK(r.summary.by_type().at(DType::Q8_0).tensors > 0);
    CHECK(r.summary.total().tensors == 594);

    RequantizeOptions rq;
    rq.in = dir.file("f32.gguf");
    rq.out = dir.file("rq8.gguf");
    rq.type = DType::Q8_0;
    rq.log = nullptr;
    TypeSummary s = requantize_model(rq);
    CHECK(s.total().tensors == 594);
    CHECK(s.total().bytes == r.summary.total().bytes);
    auto rq8 = GgufFile::open(rq.out);
    REQUIRE(rq8->tensors().size() == q->tensors().size());
    for (const GgufTensor& t : q->tensors()) {
        CAPTURE(t.name);
        const GgufTensor& u = rq8->tensor(t.name);
        CHECK(u.type == t.type);
        CHECK(std::memcmp(u.data, t.data, t.nbytes) == 0);
    }
    CHECK(rq8->get_str("drivingdepth.file_type") == "q8_0");
    CHECK(read_hparams(*rq8).anyview.embed_dim == 24);

    rq.in = dir.file("q8.gguf");
    rq.out = dir.file("q4.gguf");
    rq.type = DType::Q4_0;
    CHECK_THROWS_WITH(requantize_model(rq), (dir.file("q8.gguf") +
                                             ": tensor 'anyview.blk.0.mlp.w3.weight' is already q8_0; dd-quantize "
                                             "needs F32, F16 or BF16 tensors (quantizing twice loses precision): "
                                             "convert from the checkpoint instead")
                                                .c_str());
    CHECK(!exists(rq.out));
}

TEST_CASE("convert and requantize never write over one of their inputs, however it is spelled") {
    TempDir dir;
    const std::string cfg = fixture("drivingdepth-tiny", "config.json");
    std::filesystem::copy_file(fixture("drivingdepth-tiny", "model.safetensors"), dir.file("m.safetensors"));
    std::filesystem::copy_file(cfg, dir.file("config.json"));
    const auto before = read_bytes(dir.file("m.safetensors"));

    // The input named another way, and the config.json found beside it.
    ConvertOptions o = options(dir.file("m.safetensors"), "", dir.path + "/./m.safetensors");
    CHECK_THROWS_WITH(convert_quiet(o), (dir.path + "/./m.safetensors: the output would overwrite an input (" +
                                         dir.file("m.safetensors") + ")").c_str());
    o.out = dir.file("config.json");
    CHECK_THROWS_WITH(convert_quiet(o), (dir.file("config.json") + ": the output would overwrite an input (" +
                                         dir.path + "/config.json)").c_str());
    CHECK(read_bytes(dir.file("m.safetensors")) == before);
    CHECK(read_bytes(dir.file("config.json")) == read_bytes(cfg));

    // A missing or wrong input is named as such, not as a missing config.
    o = options(dir.file("none.safetensors"), "", dir.file("o.gguf"));
    CHECK_THROWS_WITH(convert_quiet(o), (dir.file("none.safetensors") + ": cannot open: No such file or directory").c_str());
    o.input = dir.path;
    CHECK_THROWS_WITH(convert_quiet(o), (dir.path + ": is a folder; expected a .safetensors checkpoint file").c_str());
    write_bytes(dir.file("m.gguf"), {'G', 'G', 'U', 'F', 3, 0, 0, 0});
    o.input = dir.file("m.gguf");
    CHECK_THROWS_WITH(convert_quiet(o), (dir.file("m.gguf") + ": is already a GGUF model; dd-convert reads upstream "
                                         ".safetensors checkpoints (dd-quantize changes a GGUF file's types)").c_str());
    CHECK(!exists(dir.file("o.gguf")));

    // dd-quantize: the input through a link, and a link as the output (written through).
    o = options(dir.file("m.safetensors"), "", dir.file("f32.gguf"));
    convert_quiet(o);
    std::filesystem::create_symlink("f32.gguf", dir.file("alias.gguf"));
    RequantizeOptions rq;
    rq.in = dir.file("alias.gguf");
    rq.out = dir.file("f32.gguf");
    rq.type = DType::Q8_0;
    rq.log = nullptr;
    CHECK_THROWS_WITH(requantize_model(rq), (dir.file("f32.gguf") + ": the output would overwrite the input").c_str());
    rq.in = dir.file("f32.gguf");
    rq.out = dir.file("q8.gguf");
    std::filesystem::create_symlink("q8-target.gguf", dir.file("q8.gguf"));
    CHECK_THROWS_WITH(requantize_model(rq),
                      (dir.file("q8.gguf") + ": is a link to a missing file; refusing to write through it").c_str());
    write_bytes(dir.file("q8-target.gguf"), {1, 2, 3});
    requantize_model(rq);
    CHECK(std::filesystem::is_symlink(dir.file("q8.gguf")));
    CHECK(GgufFile::open(dir.file("q8-target.gguf"))->get_str("drivingdepth.file_type") == "q8_0");
}

TEST_CASE("convert: --random writes every real shape with finite, deterministic values") {
    TempDir dir;
    const std::string cfg = fixture("drivingdepth-tiny", "config.json");
    ConvertOptions o;
    o.random = true;
    o.config = cfg;
    o.out = dir.file("r1.gguf");
    ConvertReport r = convert_quiet(o);
    CHECK(r.tensors == 594);
    CHECK(r.name == "drivingdepth-tiny (random weights, seed 20250101)");
    o.out = dir.file("r2.gguf");
    convert_quiet(o);
    CHECK(read_bytes(dir.file("r1.gguf")) == read_bytes(dir.file("r2.gguf")));
    o.seed = 7;
    o.out = dir.file("r3.gguf");
    convert_quiet(o);
    CHECK(read_bytes(dir.file("r1.gguf")) != read_bytes(dir.file("r3.gguf")));

    convert_quiet(options(fixture("drivingdepth-tiny", "model.safetensors"), cfg, dir.file("real.gguf")));
    auto g = GgufFile::open(dir.file("r1.gguf"));
    auto real = GgufFile::open(dir.file("real.gguf"));
    REQUIRE(g->tensors().size() == real->tensors().size());
    for (const GgufTensor& t : real->tensors()) {
        CAPTURE(t.name);
        const GgufTensor& u = g->tensor(t.name);
        CHECK(std::vector<int64_t>(u.ne, u.ne + u.n_dims) == std::vector<int64_t>(t.ne, t.ne + t.n_dims));
        for (float x : gguf_floats(u)) {
            const bool constant = x == 1.0f || x == 0.5f || x == 0.1f;  // norm weight, alpha, layer scale
            if (!std::isfinite(x) || (std::fabs(x) > 0.035f && !constant)) FAIL("value " << x << " out of range");
        }
    }
    for (float x : gguf_floats(g->tensor("anyview.blk.0.norm1.weight"))) CHECK(x == 1.0f);
    for (float x : gguf_floats(g->tensor("anyview.blk.0.ls1.gamma"))) CHECK(x == doctest::Approx(0.1));
    CHECK(gguf_floats(g->tensor("pixscale_head.scale_coff"))[0] == 0.5f);
    CHECK(g->get_str("drivingdepth.source_sha256") == "");

    o.config.clear();
    CHECK_THROWS_WITH(convert_quiet(o), "--random: no hyper-parameters: pass --config CONFIG.json or --preset NAME "
                                        "(da3nested-giant-large, drivingdepth-giant-large)");
}

TEST_CASE("cli: dd-convert and dd-quantize exit codes, messages and outputs") {
    const std::string conv = built_tool("dd-convert"), quant = built_tool("dd-quantize");
    if (conv.empty() || quant.empty()) {
        MESSAGE("skipped: dd-convert / dd-quantize not built (DD_BIN_DIR)");
        return;
    }
    TempDir dir;
    const std::string model = fixture("drivingdepth-tiny", "model.safetensors");
    Run help = run(conv + " --help");
    CHECK(help.rc == 0);
    CHECK(help.out.find("usage: dd-convert MODEL.safetensors") != std::string::npos);
    CHECK(run(conv).rc == 2);
    CHECK(run(conv + " " + model + " --out " + dir.file("x.gguf") + " --bogus").rc == 2);
    CHECK(run(quant + " --help").rc == 0);
    CHECK(run(quant + " a.gguf").rc == 2);

    const std::string pth = dir.file("m.pth");
    write_bytes(pth, {0x80, 2, 'x'});
    Run p = run(conv + " " + pth + " --preset drivingdepth-giant-large --out " + dir.file("p.gguf"));
    CHECK(p.rc == 1);
    CHECK(p.out.find("dd-convert: error: " + pth + ": PyTorch pickle checkpoints are not read") != std::string::npos);
    CHECK(p.out.find("python3 -c \"import torch") != std::string::npos);
    CHECK(!exists(dir.file("p.gguf")));

    const std::string f32 = dir.file("f32.gguf");
    Run c = run(conv + " " + model + " --out " + f32 + " --keep 'cam_enc.*=f16' --quiet");
    CHECK(c.rc == 0);
    CHECK(c.out.empty());
    auto g = GgufFile::open(f32);
    CHECK(g->tensor("cam_enc.trunk.0.mlp.fc2.weight").type == DType::F16);
    CHECK(g->tensor("cam_enc.trunk.0.norm1.weight").type == DType::F16);  // --keep beats the f32 rules
    CHECK(g->tensor("anyview.blk.0.attn.qkv.weight").type == DType::F32);

    const std::string q = dir.file("q.gguf");
    Run rq = run(quant + " " + f32 + " " + q + " q8_0");
    CHECK(rq.rc == 0);
    CHECK(rq.out.find("q8_0") != std::string::npos);
    auto h = GgufFile::open(q);
    CHECK(h->tensor("anyview.blk.0.mlp.w3.weight").type == DType::Q8_0);
    CHECK(h->tensor("cam_enc.trunk.0.mlp.fc2.weight").type == DType::Q8_0);  // the f16 source re-typed by the rules
    CHECK(h->tensor("cam_enc.trunk.0.norm1.weight").type == DType::F32);
    CHECK(h->tensor("metric.blk.0.mlp.fc1.weight").type == DType::F16);  // rows of 36: no whole q8_0 block

    Run bad = run(quant + " " + q + " " + dir.file("q4.gguf") + " q4_0");
    CHECK(bad.rc == 1);
    CHECK(bad.out.find("is already q8_0") != std::string::npos);
    CHECK(!exists(dir.file("q4.gguf")));
    CHECK(!exists(dir.file("q4.gguf.tmp")));
    const Run unknown_type = run(quant + " " + f32 + " " + dir.file("z.gguf") + " q3_k");
    CHECK(unknown_type.rc == 2);  // a usage error, like every other bad argument
    CHECK(unknown_type.out.find("dd-quantize: TYPE: unknown output type 'q3_k'") == 0);
}

TEST_CASE("gguf python package: converted files open with the right tensor count and types") {
    TempDir dir;
    const std::string model = fixture("drivingdepth-tiny", "model.safetensors");
    ConvertOptions o = options(model, "", dir.file("q.gguf"));
    o.type = DType::Q4_1;
    convert_quiet(o);
    convert_quiet(options(fixture("da3-nested-tiny", "model.safetensors"), "", dir.file("da3.gguf")));
    for (const std::string& f : {dir.file("q.gguf"), dir.file("da3.gguf")}) {
        Run py = run("python3 tests/gguf_convert_check.py '" + f + "'");
        if (py.rc == 3 || py.rc == 127) {
            MESSAGE("skipped: python3 or its gguf package is not installed");
            return;
        }
        REQUIRE(py.rc == 0);
        nlohmann::json j = nlohmann::json::parse(py.out);
        auto g = GgufFile::open(f);
        CHECK(j["n_tensors"].get<size_t>() == g->tensors().size());
        CHECK(j["architecture"] == "drivingdepth");
        CHECK(j["embed_dim"] == 24);
        for (const GgufTensor& t : g->tensors()) {
            CAPTURE(t.name);
            const auto& e = j["tensors"][t.name];
            std::string type = dtype_name(t.type);
            for (char& ch : type) ch = char(std::toupper(ch));
            CHECK(e[0].get<std::string>() == type);
            CHECK(e[1].get<std::vector<int64_t>>() == std::vector<int64_t>(t.ne, t.ne + t.n_dims));
        }
    }
}
