#include "runner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>

#include "da3_nested.h"
#include "lidar_prompt.h"
#include "model/cam_enc.h"
#include "model/network.h"
#include "postprocess.h"
#include "tensor/error.h"
#include "tensor/gguf.h"

namespace dd {

const char* run_mode_name(RunMode m) {
    switch (m) {
    case RunMode::Auto: return "auto";
    case RunMode::DrivingDepth: return "drivingdepth";
    case RunMode::Da3Roe: return "da3-roe";
    case RunMode::Da3: return "da3";
    }
    return "?";
}

bool run_mode_from_name(const std::string& name, RunMode* out) {
    for (RunMode m : {RunMode::Auto, RunMode::DrivingDepth, RunMode::Da3Roe, RunMode::Da3})
        if (name == run_mode_name(m)) {
            *out = m;
            return true;
        }
    return false;
}

RunMode choose_mode(const HParams& hp, const ClipData& clip, RunMode requested, std::string* reason) {
    const bool lidar = clip.has_lidar(), dd = hp.has_drivingdepth(), cam_dec = hp.cam_dec.present;
    switch (requested) {
    case RunMode::DrivingDepth:
        if (!dd) fail_as(ErrorKind::Model, "mode drivingdepth needs a model with the adapter and pixel-scale head; this one has neither");
        if (!lidar) fail("mode drivingdepth needs LiDAR; the clip has none");
        *reason = "requested";
        return requested;
    case RunMode::Da3Roe:
        if (!lidar) fail("mode da3-roe needs LiDAR; the clip has none");
        *reason = "requested";
        return requested;
    case RunMode::Da3:
        if (!cam_dec) fail_as(ErrorKind::Model, "mode da3 needs the official camera decoder (cam_dec); this model has none");
        *reason = "requested";
        return requested;
    case RunMode::Auto: break;
    }
    if (dd && lidar) {
        *reason = "model has the adapter and the clip has LiDAR";
        return RunMode::DrivingDepth;
    }
    if (lidar) {
        *reason = "model has no adapter/pixel-scale head: DA3 prior with S_pix = 1, ROE scale to the LiDAR";
        return RunMode::Da3Roe;
    }
    if (cam_dec) {
        *reason = "clip has no LiDAR: official DA3 nested metric scaling";
        return RunMode::Da3;
    }
    fail_as(ErrorKind::Model, "the clip has no LiDAR and the model has no camera decoder, so there is no way to get a metric scale "
         "(add LiDAR to the clip or use the official DA3 nested model)");
}

namespace {

void copy_in(Tensor* t, const float* src) { std::memcpy(t->data, src, t->nbytes()); }

// A network output, read once the graph is done. The inputs are checked finite, so NaN or Inf
// here comes from the weights: say so, rather than let the post-processing blame the LiDAR.
std::vector<float> read_out(const Backend& be, const Tensor* t, const char* what) {
    std::vector<float> v(size_t(t->nelements()));
    be.read(t, v.data());
    const size_t bad = size_t(std::count_if(v.begin(), v.end(), [](float x) { return !std::isfinite(x); }));
    if (bad)
        fail_as(ErrorKind::Model, "the network's %s holds %zu NaN or infinite values of %zu; the model file's weights "
                "are probably damaged", what, bad, v.size());
    return v;
}

} // namespace

RunResult run_clip(const GgufFile& model, const HParams& hp, const ClipData& clip, const RunOptions& opt) {
    RunResult r;
    r.mode = choose_mode(hp, clip, opt.mode, &r.mode_reason);
    r.T = clip.T;
    r.V = clip.V;
    r.H = clip.H;
    r.W = clip.W;
    if (clip.H != hp.pre.image_h || clip.W != hp.pre.image_w)
        fail_as(ErrorKind::Model, "clip is %dx%d but the model runs at %dx%d", clip.W, clip.H, hp.pre.image_w, hp.pre.image_h);

    ClipShape shape{clip.T, clip.V, clip.H, clip.W};
    Graph g;
    NetworkInputs in = make_network_inputs(g, hp, shape);
    copy_in(in.images, clip.images.data());
    if (in.pose) {
        const auto pose = pose_encoding(clip.w2c, clip.K, clip.S(), clip.H, clip.W);
        copy_in(in.pose, pose.data());
    }
    const bool use_adapter = r.mode == RunMode::DrivingDepth;
    if (in.sp_depth) {
        if (use_adapter) build_lidar_prompt(clip.sparse_depth.data(), clip.T, clip.V, clip.H, clip.W, in.sp_depth->f32());
    }
    GraphWeights weights(g, model);
    weights.use_tables(opt.tables);
    NetworkOptions nopt;
    nopt.adapter = use_adapter;
    nopt.camera_decoder = r.mode == RunMode::Da3;
    nopt.metric_depth = r.mode == RunMode::Da3;
    nopt.image_chunk = opt.image_chunk;
    NetworkOutputs net = build_network(weights, hp, in, shape, nopt);
    if (!net.sky) fail_as(ErrorKind::Model, "%s: the model has no metric branch with a sky head", model.path().c_str());
    for (Tensor* t : {net.prior_depth, net.prior_conf, net.pix_scale, net.pix_conf, net.sky, net.metric_depth, net.cam_pose})
        if (t) g.output(t);

    std::unique_ptr<Backend> own;
    Backend* backend = opt.shared_backend;
    if (!backend) {
        own = make_backend(opt.backend, opt.threads);
        backend = own.get();
    }
    ComputeOptions copt;
    copt.profile = true;
    if (opt.progress)
        copt.progress = [&](int done, int total, int stage) {
            return opt.progress(g.stages()[size_t(stage)], double(done) / double(total));
        };
    auto t0 = std::chrono::steady_clock::now();
    backend->compute(g, copt);
    auto t1 = std::chrono::steady_clock::now();
    r.network_seconds = std::chrono::duration<double>(t1 - t0).count();
    r.stages = backend->stage_stats();
    r.peak_activation_bytes = backend->peak_bytes();

    r.prior_depth = read_out(*backend, net.prior_depth, "relative depth");
    const auto conf = read_out(*backend, net.prior_conf, "depth confidence");
    const auto sky = read_out(*backend, net.sky, "sky map");
    const int64_t n = int64_t(r.prior_depth.size());
    if (r.mode == RunMode::Da3) {
        const auto metric = read_out(*backend, net.metric_depth, "metric depth");
        const auto pose = read_out(*backend, net.cam_pose, "camera poses");
        Da3NestedInputs di;
        di.S = clip.S();
        di.H = clip.H;
        di.W = clip.W;
        di.prior_depth = r.prior_depth.data();
        di.prior_conf = conf.data();
        di.metric_depth = metric.data();
        di.sky = sky.data();
        di.cam_pose = pose.data();
        di.sky_threshold = hp.pre.sky_threshold;
        Da3NestedResult d = da3_nested_postprocess(di);
        r.depth = std::move(d.depth);
        r.depth_conf = std::move(d.depth_conf);
        r.sky_mask = std::move(d.sky_mask);
        r.scale = d.scale;
        r.sky_depth = d.sky_fill;
        r.pred_w2c = std::move(d.extrinsics);
        r.pred_K = std::move(d.intrinsics);
        r.pix_scale.assign(size_t(n), 1.0f);
        r.org_depth.resize(size_t(n));
        for (int64_t i = 0; i < n; ++i) r.org_depth[size_t(i)] = r.prior_depth[size_t(i)] * r.scale;
    } else {
        r.pix_scale = net.pix_scale ? read_out(*backend, net.pix_scale, "pixel scale") : std::vector<float>(size_t(n), 1.0f);
        if (net.pix_conf) r.pix_conf = read_out(*backend, net.pix_conf, "pixel-scale confidence");
        NestedInputs ni;
        ni.prior_depth = r.prior_depth.data();
        ni.pix_scale = r.pix_scale.data();
        ni.prior_conf = conf.data();
        ni.sky = sky.data();
        ni.lidar = clip.sparse_depth.data();
        ni.n_images = clip.S();
        ni.height = clip.H;
        ni.width = clip.W;
        const PostprocessOptions po = postprocess_options(hp.pre);
        NestedOutputs o = postprocess_nested(ni, po);
        r.depth = std::move(o.depth);
        r.depth_conf = std::move(o.depth_conf);
        r.org_depth = std::move(o.org_depth);
        r.sky_mask = std::move(o.sky_mask);
        r.scale = o.roe.scale;
        r.sky_depth = o.sky_depth;
    }
    r.post_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    return r;
}

} // namespace dd
