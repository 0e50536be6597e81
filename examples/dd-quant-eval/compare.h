// The error a variant's output has against the reference (F32) run, on what users see: the
// final depth, the pixel-scale map S_pix and the edge sharpness of the depth (EdgeCR).
#pragma once
#include <vector>

#include "pipeline/clip.h"
#include "pipeline/runner.h"

namespace ddqe {

struct OutputError {
    double absrel = 0, delta1 = 0;          // depth vs the reference depth, non-sky pixels (δ1 in %)
    double max_dspix = 0, mean_dspix = 0;   // |S_pix - S_pix,ref| over all pixels
    double edge_cr = 0, delta_edge_cr = 0;  // mean EdgeCR over the views, and minus the reference's
    double sky_changed = 0;                 // % of pixels whose sky mask differs from the reference's
    double scale_change = 0;                // % change of the global scale s_g (ROE or least squares)
    double absrel_same_scale = 0;           // AbsRel with the variant's depth taken at the reference's s_g
};

// What every comparison needs from the reference run, computed once.
struct Reference {
    dd::RunResult run;
    std::vector<std::vector<float>> gray;  // per image, the metrics' grey image
    double edge_cr = 0;
};

Reference make_reference(dd::RunResult run, const dd::ClipData& clip);
// Mean EdgeCR over the images of a run (views where it is undefined are skipped).
double mean_edge_cr(const dd::RunResult& run, const std::vector<std::vector<float>>& gray);
OutputError compare_outputs(const dd::RunResult& got, const Reference& ref);

} // namespace ddqe
