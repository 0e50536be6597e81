// Masked nearest resize (utils3d masked_nearest_resize @ 878c0ec, pipeline.md §7), shared by the
// multi-resolution LiDAR prompt and the ROE global scale. Every target pixel takes the valid
// source pixel nearest to its centre inside its window; all maps resized with one selection use
// the same source pixel, so the selection is computed once and then gathered per map.
//
// The geometry is evaluated exactly (integer arithmetic on the rational pixel centres). Among
// equidistant candidates the first in row-major window order wins; upstream decides those ties
// by float32 rounding, so comparisons with upstream must accept any equidistant candidate
// (masked_nearest_ties lists them).
#pragma once
#include <cstdint>
#include <vector>

namespace dd {

struct MaskedResize {
    int src_h = 0, src_w = 0, dst_h = 0, dst_w = 0;
    // Per target pixel (row-major): flat source index row * src_w + col. Where no admissible
    // source pixel exists this is upstream's fallback, the window's top-left cell (or pixel
    // (0, 0) when that cell is padding), and valid is 0.
    std::vector<int32_t> src;
    std::vector<uint8_t> valid;

    // out[t] = img[src[t]]: img is src_h x src_w, out dst_h x dst_w, both row-major.
    void gather(const float* img, float* out) const;
};

// Selection for one src_h x src_w map with validity `mask` (nonzero = valid) to dst_h x dst_w.
MaskedResize masked_nearest_resize(const uint8_t* mask, int src_h, int src_w, int dst_h, int dst_w);

// Every admissible source pixel at the minimal distance for target pixel (row, col), as flat
// source indices in window order; empty when none is admissible. The first one is what
// masked_nearest_resize picks; upstream may pick any of them.
std::vector<int32_t> masked_nearest_ties(const uint8_t* mask, int src_h, int src_w, int dst_h, int dst_w,
                                         int row, int col);

} // namespace dd
