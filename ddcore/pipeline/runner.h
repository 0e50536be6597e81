// Runs one preprocessed clip through the whole model: LiDAR prompt, network graph on a
// backend, and the post-processing of the chosen mode.
//   drivingdepth: adapter + pixel-scale head, ROE global scale to the LiDAR, sky cap 400
//   da3-roe:      a model without adapter/head (or asked not to use it) but with LiDAR:
//                 S_pix = 1, ROE to the LiDAR
//   da3:          no LiDAR: the official DA3 nested pipeline (camera decoder, focal/300 metric
//                 scaling, least-squares scale, sky cap 200)
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "clip.h"
#include "model/hparams.h"
#include "model/precomputed.h"
#include "tensor/backend.h"

namespace dd {

class GgufFile;

enum class RunMode { Auto, DrivingDepth, Da3Roe, Da3 };
const char* run_mode_name(RunMode m);
bool run_mode_from_name(const std::string& name, RunMode* out);

struct RunOptions {
    RunMode mode = RunMode::Auto;
    std::string backend = "cpu";  // make_backend name, used when `shared_backend` is null
    // A backend kept by the caller across clips (a GPU keeps its uploaded weights); the caller
    // serialises runs on it. Null: a fresh backend named by `backend` for this clip.
    Backend* shared_backend = nullptr;
    int threads = 0;        // <= 0: all cores
    int image_chunk = 4;    // images per chunk for full-resolution work
    const PrecomputedTables* tables = nullptr;  // from the model's load (precomputed.h); optional
    // Called with the stage name and the fraction of graph nodes done; return false to cancel.
    std::function<bool(const std::string& stage, double fraction)> progress;
};

struct RunResult {
    RunMode mode = RunMode::Auto;
    std::string mode_reason;             // why this mode (printed by the tools)
    int T = 0, V = 0, H = 0, W = 0;
    // Per image H·W, frame-major.
    std::vector<float> depth;            // final metric depth, sky filled
    std::vector<float> depth_conf;       // confidence, 1 in the sky
    std::vector<float> org_depth;        // scale · D_prior
    std::vector<float> prior_depth;      // D_prior (relative)
    std::vector<float> pix_scale;        // S_pix (1 without the head)
    std::vector<float> pix_conf;         // C (empty without the head)
    std::vector<uint8_t> sky_mask;       // 1 = sky
    float scale = 0;                     // s_g (ROE) or the least-squares scale (da3)
    float sky_depth = 0;                 // value written into sky pixels
    std::vector<float> pred_w2c, pred_K; // da3 mode: predicted cameras (S·12, S·9)
    std::vector<StageStats> stages;      // network time per stage
    double network_seconds = 0, post_seconds = 0;
    size_t peak_activation_bytes = 0;
};

RunMode choose_mode(const HParams& hp, const ClipData& clip, RunMode requested, std::string* reason);
RunResult run_clip(const GgufFile& model, const HParams& hp, const ClipData& clip, const RunOptions& opt);

} // namespace dd
