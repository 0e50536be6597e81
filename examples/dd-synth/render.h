// One camera view: a ray through every pixel centre (u + ½, v + ½), shaded with a sun (with
// shadows), sky light and a little haze; the ground-truth depth is the hit's camera z, exact for
// that pixel centre, and 0 for sky.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "rig.h"
#include "scene.h"

namespace synth {

struct View {
    int width = 0, height = 0;
    std::vector<uint8_t> rgb;   // width·height·3
    std::vector<float> depth;   // width·height, camera z in metres; 0 = sky (no surface)
};

// K: 3×3 row-major pixel intrinsics; cam_to_world: OpenCV camera axes. rgb = false: depth only.
View render_view(const Scene& s, const std::array<double, 9>& K, const Pose& cam_to_world, int width, int height,
                 bool rgb = true);

} // namespace synth
