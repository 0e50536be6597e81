// C++ bridge for tools and tests: a RawClip (e.g. from clip.json) seen as the C API's dd_clip,
// which points into the RawClip's memory; and the fixed-seed LiDAR subsampling of dd-run.
#include <cstdint>
#include <vector>

#include "dd.h"
#include "pipeline/clip.h"

struct CClip {
    std::vector<dd_view> views;
    std::vector<dd_lidar> lidar;
    dd_clip clip;
};

// `raw` must outlive the result.
CClip to_c_clip(const dd::RawClip& raw);

// --lidar-keep: keep a fixed-seed fraction of the LiDAR points (or sparse-depth pixels).
void keep_lidar_fraction(dd::RawClip& raw, double fraction, uint32_t seed);
