#include "network.h"

#include <algorithm>

#include "adapter.h"
#include "cam_dec.h"
#include "cam_enc.h"
#include "dpt.h"
#include "tensor/error.h"
#include "vit.h"

namespace dd {

namespace {

// The images [begin, end) of a head input.
HeadInput chunk_of(const HeadInput& in, int64_t begin, int64_t end) {
    HeadInput c = in;
    for (Tensor*& f : c.feats) f = slice(f, 2, begin, end);
    if (c.prompt) c.prompt = slice(c.prompt, 3, begin, end);
    return c;
}

// Appends per-chunk results along the image dimension (maps (W, H, C, S)).
Tensor* append_images(Tensor* acc, Tensor* part) { return acc ? concat(acc, part, 3) : part; }

} // namespace

NetworkInputs make_network_inputs(Graph& g, const HParams& hp, const ClipShape& c) {
    NetworkInputs in;
    in.images = g.input(DType::F32, c.W, c.H, 3, c.S(), "images");
    if (hp.cam_enc.present) in.pose = g.input(DType::F32, 9, c.S(), 1, 1, "pose_encoding");
    if (hp.has_drivingdepth()) in.sp_depth = g.input(DType::F32, c.W, c.H, hp.adapter.prompt_channels, c.S(), "sp_depth");
    return in;
}

NetworkOutputs build_network(GraphWeights& w, const HParams& hp, const NetworkInputs& in, const ClipShape& c,
                             const NetworkOptions& opt) {
    NetworkOutputs out;
    auto name = [&](const std::string& key, Tensor* t) {
        if (opt.intermediates && t) out.named[key] = t;
    };
    const int patch = hp.anyview.patch;
    if (c.H % patch || c.W % patch)
        fail("image size %dx%d is not a multiple of the patch size %d", c.W, c.H, patch);
    HeadInput head_in;
    head_in.ph = c.H / patch;
    head_in.pw = c.W / patch;
    head_in.H = c.H;
    head_in.W = c.W;

    // Any-view branch.
    Tensor* cam_tok = nullptr;
    if (hp.cam_enc.present) {
        w.graph().set_stage("camera encoder");
        cam_tok = cam_enc_forward(Module(w, "cam_enc."), hp.cam_enc, in.pose);
        name("cam_enc.cam_token", cam_tok);
    }
    w.graph().set_stage("any-view backbone");
    const Module av(w, "anyview.");
    VitOutputs vo = vit_forward(av, hp.anyview, in.images, cam_tok);
    name("anyview.tokens_in", vo.tokens_in);
    for (size_t i = 0; i < vo.block_out.size(); ++i) name("anyview.block_out." + std::to_string(i), vo.block_out[i]);
    for (size_t k = 0; k < vo.feats.size(); ++k) {
        name("anyview.feat." + std::to_string(k), vo.feats[k]);
        name("anyview.cam_feat." + std::to_string(k), vo.cam_feats[k]);
    }
    if (opt.camera_decoder) {
        w.graph().set_stage("camera decoder");
        if (!hp.cam_dec.present) fail("the model has no camera decoder (DA3 nested mode needs one)");
        out.cam_pose = cam_dec_forward(Module(w, "cam_dec."), vo.cam_feats.back());
        name("cam_dec.pose_enc", out.cam_pose);
    }
    head_in.feats = vo.feats;
    w.graph().set_stage("DualDPT head");
    const int64_t S = c.S(), step = std::max(1, opt.image_chunk);
    DualDptOutputs prior{nullptr, nullptr};
    for (int64_t b = 0; b < S; b += step) {
        DualDptOutputs part = dualdpt_forward(Module(w, "anyview_head."), hp.anyview_head, chunk_of(head_in, b, std::min(S, b + step)));
        prior.depth = append_images(prior.depth, part.depth);
        prior.conf = append_images(prior.conf, part.conf);
    }
    out.prior_depth = prior.depth;
    out.prior_conf = prior.conf;
    name("anyview.prior_depth", prior.depth);
    name("anyview.prior_depth_conf", prior.conf);

    // Adapter + pixel-scale head (DrivingDepth only).
    if (hp.has_drivingdepth() && opt.adapter) {
        if (!in.sp_depth || !cam_tok) fail("the DrivingDepth adapter needs the LiDAR prompt and camera tokens");
        w.graph().set_stage("adapter");
        Tensor* depth_tokens = nullptr;
        for (int64_t b = 0; b < S; b += step) {
            Tensor* part = depth_encoder_forward(Module(w, "adapter.denc."), hp.anyview, slice(in.sp_depth, 3, b, std::min(S, b + step)));
            depth_tokens = depth_tokens ? concat(depth_tokens, part, 2) : part;
        }
        name("anyview.depth_tokens", depth_tokens);
        const int64_t D = hp.anyview.embed_dim;
        Tensor* ctx = concat(reshape(cam_tok, D, 1, c.S()), depth_tokens, 1);
        HeadInput pix_in = head_in;
        pix_in.feats.clear();
        for (size_t k = 0; k < vo.out_x.size(); ++k) {
            AdapterLayerOutputs a = adapter_layer(Module(w, "adapter."), av["norm"], hp.anyview, vo.out_x[k],
                                                  vo.out_local[k], ctx, c.T, c.V, head_in.ph, head_in.pw);
            name("adapter.cross_modal." + std::to_string(k), a.cross_modal);
            name("adapter.cross_view_frame." + std::to_string(k), a.cross_view);
            name("adapter.fusion_feat." + std::to_string(k), a.fused);
            pix_in.feats.push_back(a.fused);
        }
        w.graph().set_stage("pixel-scale head");
        pix_in.prompt = concat(in.sp_depth, prior.depth, 2);
        PixScaleOutputs px{nullptr, nullptr, nullptr};
        for (int64_t b = 0; b < S; b += step) {
            PixScaleOutputs part = pixscale_forward(Module(w, "pixscale_head."), hp.pixscale_head, chunk_of(pix_in, b, std::min(S, b + step)));
            px.logits = append_images(px.logits, part.logits);
            px.scale = append_images(px.scale, part.scale);
            px.conf = append_images(px.conf, part.conf);
        }
        out.pix_scale = px.scale;
        out.pix_conf = px.conf;
        name("pix_scale_head.logits", px.logits);
        name("anyview.pix_scale", px.scale);
        name("anyview.pix_scale_conf", px.conf);
        name("anyview.depth_corrected", mul(prior.depth, px.scale));
    }

    // Metric branch: the sky map (and, on request, metric depth).
    if (hp.metric_head.present) {
        w.graph().set_stage("metric backbone");
        VitOutputs mo = vit_forward(Module(w, "metric."), hp.metric, in.images, nullptr);
        for (size_t k = 0; k < mo.feats.size(); ++k) name("metric.feat." + std::to_string(k), mo.feats[k]);
        w.graph().set_stage("metric head");
        HeadInput min = head_in;
        min.feats = mo.feats;
        MetricDptOutputs md{nullptr, nullptr};
        for (int64_t b = 0; b < S; b += step) {
            MetricDptOutputs part = metric_dpt_forward(Module(w, "metric_head."), hp.metric_head, chunk_of(min, b, std::min(S, b + step)),
                                                       opt.metric_depth || opt.intermediates);
            md.sky = part.sky ? append_images(md.sky, part.sky) : md.sky;
            md.depth = part.depth ? append_images(md.depth, part.depth) : md.depth;
        }
        out.sky = md.sky;
        out.metric_depth = md.depth;
        name("metric.sky", md.sky);
        name("metric.depth", md.depth);
        name("metric.raw_depth", md.depth);  // the official fixture's name for it
    }
    return out;
}

} // namespace dd
