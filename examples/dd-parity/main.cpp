// dd-parity FIXTURE_DIR: runs the network on a golden fixture (tensors produced by the upstream
// PyTorch code) and compares every intermediate and output it names, as a table.
// Exit 0 when every compared tensor is within tolerance, 1 otherwise, 2 on usage errors.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include "cli_args.h"

#include "convert.h"
#include "model/cam_enc.h"
#include "model/network.h"
#include "model/weight_check.h"
#include "pipeline/da3_nested.h"
#include "pipeline/postprocess.h"
#include "tensor/backend.h"
#include "tensor/error.h"
#include "tensor/gguf.h"
#include "tensor/safetensors.h"

using namespace dd;

namespace {

struct Options {
    std::string fixture, gguf, backend = "cpu";
    int threads = 0;
    double tol = 1e-4;
    bool verbose = false;
};

void usage() {
    std::puts("usage: dd-parity FIXTURE_DIR [--gguf MODEL.gguf] [--backend cpu|cpu:bf16|cuda|cuda:bf16] [--threads N] [--tol 1e-4]\n"
              "                 [--verbose]\n"
              "Runs the network on FIXTURE_DIR/inputs.safetensors and compares with expected.safetensors.\n"
              "Without --gguf, FIXTURE_DIR/model.safetensors (+ config.json) is converted to F32 first.\n"
              "Error measure per tensor: max|ours - expected| / max|expected| (scale-aware relative), and the\n"
              "share of elements off by more than the tolerance times max|expected| (for masks: pixels that flip).");
}

void copy_into(Tensor* t, const std::vector<float>& v, const char* what) {
    if (int64_t(v.size()) != t->nelements())
        fail("%s: %zu values, the network expects %lld", what, v.size(), (long long)t->nelements());
    std::memcpy(t->data, v.data(), v.size() * sizeof(float));
}

// over: the fraction of elements off by more than the tolerance (for a mask, the pixels that flip).
struct Row { std::string name; std::string shape; double abs_err, rel_err, over; bool ok; };

// nlohmann's message without its "[json.exception.type_error.304] " tag.
std::string json_reason(const nlohmann::json::exception& e) {
    const std::string w = e.what();
    const size_t at = w.find("] ");
    return at == std::string::npos ? w : w.substr(at + 2);
}

int run(const Options& o) {
    const std::string dir = o.fixture;
    nlohmann::json cfg;
    {
        std::ifstream f(dir + "/config.json");
        if (!f) fail("%s/config.json: cannot open", dir.c_str());
        try {
            cfg = nlohmann::json::parse(f);
        } catch (const nlohmann::json::exception& e) {
            fail("%s/config.json: %s", dir.c_str(), json_reason(e).c_str());
        }
    }
    ClipShape clip;
    try {
        const auto& rt = cfg.at("runtime");
        clip.T = rt.at("T_frames").get<int>();
        clip.V = rt.at("V_views").get<int>();
        clip.H = rt.at("H").get<int>();
        clip.W = rt.at("W").get<int>();
    } catch (const nlohmann::json::exception& e) {
        fail("%s/config.json: runtime: %s (expected integers runtime.T_frames, V_views, H and W)", dir.c_str(),
             json_reason(e).c_str());
    }

    std::string gguf_path = o.gguf;
    if (gguf_path.empty()) {
        gguf_path = strfmt("/tmp/dd-parity-%d.gguf", int(getpid()));
        ConvertOptions co;
        co.input = dir + "/model.safetensors";
        co.config = dir + "/config.json";
        co.out = gguf_path;
        co.log = nullptr;
        convert_model(co);
    }
    auto model = GgufFile::open(gguf_path);
    if (o.gguf.empty()) unlink(gguf_path.c_str());  // the mapping stays valid
    const HParams hp = read_hparams(*model);
    check_model_tensors(*model, hp);

    auto inputs = SafetensorsFile::open(dir + "/inputs.safetensors");
    auto expected = SafetensorsFile::open(dir + "/expected.safetensors");

    Graph g;
    NetworkInputs in = make_network_inputs(g, hp, clip);
    copy_into(in.images, inputs->to_floats("image"), "inputs image");
    std::vector<float> pose;
    if (in.pose) {
        pose = pose_encoding(inputs->to_floats("extrinsics_w2c"), inputs->to_floats("intrinsics"), clip.S(), clip.H,
                             clip.W);
        copy_into(in.pose, pose, "pose encoding");
    }
    if (in.sp_depth) copy_into(in.sp_depth, expected->to_floats("prompt.packed_sparse_depth"), "prompt");

    GraphWeights weights(g, *model);
    NetworkOptions nopt;
    nopt.intermediates = true;
    nopt.camera_decoder = hp.cam_dec.present && expected->find("cam_dec.pose_enc");
    NetworkOutputs net = build_network(weights, hp, in, clip, nopt);
    // A model that cannot make the fixture's outputs would compare a fraction of it and pass.
    if (expected->find("roe.scale") && !net.pix_scale)
        fail("%s: the fixture holds DrivingDepth outputs, but %s has no adapter and pixel-scale head; pass the "
             "fixture's own model with --gguf, or none", dir.c_str(), gguf_path.c_str());
    if (expected->find("align.scale_factor") && !hp.cam_dec.present)
        fail("%s: the fixture holds DA3 nested outputs, but %s has no camera decoder; pass the fixture's own model "
             "with --gguf, or none", dir.c_str(), gguf_path.c_str());
    for (auto& [name, t] : net.named)
        if (expected->find(name)) g.output(t);
    auto backend = make_backend(o.backend, o.threads);
    backend->compute(g);

    std::vector<Row> rows;
    auto compare = [&](const std::string& name, const std::vector<float>& ours, double tol) {
        const std::vector<float> ref = expected->to_floats(name);
        Row r{name, expected->get(name).shape_str(), 0, 0, 1, false};
        if (ref.size() != ours.size()) {
            r.rel_err = INFINITY;
        } else {
            double num = 0, den = 1e-30;
            bool finite = true;
            for (size_t i = 0; i < ref.size(); ++i) {
                finite = finite && std::isfinite(ours[i]);
                num = std::fmax(num, std::fabs(double(ours[i]) - ref[i]));
                den = std::fmax(den, std::fabs(double(ref[i])));
            }
            r.abs_err = num;
            r.rel_err = finite ? num / den : INFINITY;
            size_t over = 0;
            for (size_t i = 0; i < ref.size(); ++i) over += !(std::fabs(double(ours[i]) - ref[i]) <= tol * den);
            r.over = ref.empty() ? 0 : double(over) / double(ref.size());
        }
        r.ok = r.rel_err <= tol;
        rows.push_back(r);
    };
    if (!pose.empty() && expected->find("cam_enc.pose_encoding")) compare("cam_enc.pose_encoding", pose, o.tol);
    for (const SafetensorsTensor& e : expected->tensors()) {
        auto it = net.named.find(e.name);
        if (it == net.named.end()) continue;
        std::vector<float> ours(size_t(it->second->nelements()));
        backend->read(it->second, ours.data());
        compare(e.name, ours, o.tol);
    }
    // Official DA3 nested post-processing (fixtures of the official code).
    auto read_all = [&](Tensor* t) {
        std::vector<float> v(size_t(t->nelements()));
        backend->read(t, v.data());
        return v;
    };
    if (net.cam_pose && expected->find("align.scale_factor")) {
        const auto depth = read_all(net.prior_depth), conf = read_all(net.prior_conf);
        const auto metric = read_all(net.metric_depth), sky = read_all(net.sky), pose = read_all(net.cam_pose);
        Da3NestedInputs di;
        di.S = clip.S();
        di.H = clip.H;
        di.W = clip.W;
        di.prior_depth = depth.data();
        di.prior_conf = conf.data();
        di.metric_depth = metric.data();
        di.sky = sky.data();
        di.cam_pose = pose.data();
        di.sky_threshold = hp.pre.sky_threshold;
        const Da3NestedResult r = da3_nested_postprocess(di);
        auto bytes = [](const std::vector<unsigned char>& m) { return std::vector<float>(m.begin(), m.end()); };
        compare("anyview.pred_extrinsics", r.pred_extrinsics, o.tol);
        compare("anyview.pred_intrinsics", r.intrinsics, o.tol);
        compare("metric.depth_scaled", r.metric_depth_scaled, o.tol);
        compare("align.median_conf", {r.median_conf}, o.tol);
        compare("align.mask", bytes(r.align_mask), o.tol);
        compare("align.scale_factor", {r.scale}, o.tol);
        compare("nested.sky_max_depth", {r.sky_fill}, o.tol);
        compare("output.depth", r.depth, o.tol);
        compare("output.depth_conf", r.depth_conf, o.tol);
        compare("output.extrinsics", r.extrinsics, o.tol);
        compare("output.intrinsics", r.intrinsics, o.tol);
        compare("output.scale_factor", {r.scale}, o.tol);
    }
    // DrivingDepth post-processing: ROE global scale to the LiDAR, sky fill.
    if (net.pix_scale && expected->find("roe.scale")) {
        const auto depth = read_all(net.prior_depth), conf = read_all(net.prior_conf);
        const auto scale = read_all(net.pix_scale), sky = read_all(net.sky);
        const auto lidar = inputs->to_floats("sparse_depth");
        NestedInputs ni;
        ni.prior_depth = depth.data();
        ni.pix_scale = scale.data();
        ni.prior_conf = conf.data();
        ni.sky = sky.data();
        ni.lidar = lidar.data();
        ni.n_images = clip.S();
        ni.height = clip.H;
        ni.width = clip.W;
        const PostprocessOptions po = postprocess_options(hp.pre);
        const NestedOutputs r = postprocess_nested(ni, po);
        // Values after s_g get 2e-4: the fixture README admits the neighbouring ROE candidate.
        const double after_sg = std::max(o.tol, 2e-4);
        std::vector<float> non_sky(r.sky_mask.size());
        for (size_t i = 0; i < non_sky.size(); ++i) non_sky[i] = r.sky_mask[i] ? 0.0f : 1.0f;
        compare("nested.non_sky_mask", non_sky, 0);
        compare("roe.align_mask", std::vector<float>(r.align_mask.begin(), r.align_mask.end()), 0);
        compare("roe.scale", {r.roe.scale}, after_sg);
        compare("roe.loss", {r.roe.loss}, after_sg);
        compare("nested.sky_max_depth", {r.sky_depth}, after_sg);
        compare("output.depth", r.depth, after_sg);
        compare("output.depth_conf", r.depth_conf, o.tol);
        compare("output.org_depth", r.org_depth, after_sg);
        compare("output.sky_mask", std::vector<float>(r.sky_mask.begin(), r.sky_mask.end()), 0);
        compare("output.scale_factor", {r.roe.scale}, after_sg);
        std::printf("ROE: s_g %.7f at sample %lld (fixture: %.7f at %lld), %lld valid samples\n", r.roe.scale,
                    (long long)r.roe.index, expected->to_floats("roe.scale")[0],
                    (long long)expected->to_floats("roe.index")[0], (long long)r.roe.n_valid);
    }
    int failed = 0;
    std::printf("| tensor | shape | max abs err | rel err | elements over tol | |\n|---|---|---:|---:|---:|---|\n");
    for (const Row& r : rows) {
        failed += !r.ok;
        std::printf("| %s | %s | %.3g | %.3g | %.3g %% | %s |\n", r.name.c_str(), r.shape.c_str(), r.abs_err, r.rel_err,
                    100 * r.over, r.ok ? "ok" : "FAIL");
    }
    std::printf("\n%s (backend %s): %zu tensors compared, %d over tolerance %.1g; activation arena %.1f MB (%.1f MB without reuse)\n",
                dir.c_str(), backend->name().c_str(), rows.size(), failed, o.tol, backend->peak_bytes() / 1e6, backend->naive_bytes() / 1e6);
    return failed ? 1 : 0;
}

} // namespace

int main(int argc, char** argv) {
    Options o;
    dd::cli::Args args("dd-parity", argc, argv);
    while (args.next()) {
        const std::string& a = args.arg();
        if (a == "--help" || a == "-h") { usage(); return 0; }
        if (a == "--gguf") o.gguf = args.value();
        else if (a == "--backend") o.backend = args.value();
        else if (a == "--threads") o.threads = int(args.integer(0, 4096));
        else if (a == "--tol") {
            o.tol = args.number();
            if (!(o.tol >= 0)) args.fail("--tol must be >= 0");  // 0: exact match
        } else if (a == "--verbose") o.verbose = true;
        else if (args.is_option()) args.fail("unknown option '" + a + "'");
        else o.fixture = a;
    }
    if (o.fixture.empty()) { usage(); return 2; }
    try {
        return run(o);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "dd-parity: %s\n", e.what());
        return 1;
    }
}
