// The nested network (model.md §1, §9.1–9.2) as one graph: CameraEnc, any-view ViT-G with the
// adapter at its out layers, DualDPT prior, pixel-scale head, and the metric ViT-L + DPT for
// the sky. Post-processing (ROE global scale, sky fill) lives in the pipeline.
#pragma once
#include <map>
#include <string>

#include "hparams.h"
#include "weights.h"

namespace dd {

struct ClipShape {
    int T = 0, V = 0;  // frames × views; images are frame-major s = t·V + v
    int H = 0, W = 0;  // network resolution
    int S() const { return T * V; }
};

struct NetworkInputs {
    Tensor* images = nullptr;    // (W, H, 3, S) ImageNet-normalised
    Tensor* pose = nullptr;      // (9, S) pose encoding (cam_enc.h)
    Tensor* sp_depth = nullptr;  // (W, H, 8, S) packed LiDAR prompt; null without an adapter
};

struct NetworkOptions {
    bool metric_depth = false;  // also compute the metric branch's depth (DD needs only sky)
    bool camera_decoder = false;// run the official camera decoder (DA3 nested mode)
    bool adapter = true;        // run adapter + pixel-scale head when the model has them
    bool intermediates = false; // name every intermediate in NetworkOutputs::named (parity tests)
    // Full-resolution work (depth encoder, DPT heads) runs this many images at a time, so its
    // big maps (e.g. 128 × 280 × 504 per image) never exist for the whole clip at once.
    int image_chunk = 4;
};

struct NetworkOutputs {
    Tensor* prior_depth = nullptr;  // (W, H, 1, S) D_prior
    Tensor* prior_conf = nullptr;   // (W, H, 1, S) exp+1 confidence
    Tensor* pix_scale = nullptr;    // (W, H, 1, S) S_pix; null without adapter + head
    Tensor* pix_conf = nullptr;     // (W, H, 1, S) C
    Tensor* sky = nullptr;          // (W, H, 1, S) metric sky map (ReLU)
    Tensor* metric_depth = nullptr; // (W, H, 1, S) when asked
    Tensor* cam_pose = nullptr;     // (9, S) CameraDec pose encodings (DA3 mode)
    std::map<std::string, Tensor*> named;  // fixture names → tensors (intermediates option)
};

// Leaves for the inputs, to be filled by the caller.
NetworkInputs make_network_inputs(Graph& g, const HParams& hp, const ClipShape& c);
NetworkOutputs build_network(GraphWeights& w, const HParams& hp, const NetworkInputs& in, const ClipShape& c,
                             const NetworkOptions& opt);

} // namespace dd
