// Colour images of the outputs: the upstream saver's depth_vis (matplotlib "Spectral" on
// inverse depth, pipeline.md §10) and the S_pix map (grey ≈ 1, blue < 1, red > 1).
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace dd {

// matplotlib's "Spectral" colormap: LinearSegmentedColormap.from_list over the 11 ColorBrewer
// Spectral anchors (#9e0142 … #5e4fa2, evenly spaced), N = 256 entries, RGB in [0, 1].
const std::array<std::array<double, 3>, 256>& spectral_lut();

// cm(x) for a float32 x as matplotlib evaluates it (index = int(x·256), 1.0 → 255; x < 0 → entry
// 0, x > 1 → entry 255), then ×255 truncated to uint8. NaN gives matplotlib's "bad" colour (black).
std::array<uint8_t, 3> spectral_rgb8(float x);

// Upstream visualize_depth: on a copy of depth, valid = depth > 0 → 1/depth (float32);
// lo/hi = np.percentile 2 / 98 of the valid inverse depths (0, 0 when ≤ 10 are valid; lo == hi
// widened by ±1e-6); t = clip((v − lo)/(hi − lo), 0, 1) with numpy 1.x float32 arithmetic
// (lo and hi − lo rounded to float32); colour = spectral_rgb8(1 − t). Invalid pixels keep their
// own value (usually 0, so t = 0: the colour of the farthest depth). Returns width·height RGB.
std::vector<uint8_t> depth_vis_rgb(const float* depth, size_t n);

// S_pix colour map (ours, not upstream): l = clamp(log(s) / log(max_ratio), −1, 1); colour =
// grey (128, 128, 128) blended linearly by |l| towards blue (33, 102, 172) for s < 1 or red
// (178, 24, 43) for s > 1, rounded. So s = 1 is grey and s = max_ratio (or 1/max_ratio) is fully
// red (blue). Non-finite or s ≤ 0: black. Returns n RGB triples.
std::vector<uint8_t> pix_scale_vis_rgb(const float* s, size_t n, float max_ratio = 2.0f);

} // namespace dd
