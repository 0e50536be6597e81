// dd-eval's inputs: which views PRED holds, the matching GT / sky / image files, and how a view's
// relative name maps to camera, frame and clip (docs/dd-eval.md).
#pragma once
#include <string>
#include <vector>

#include "pipeline/lidar_io.h"

namespace ddeval {

struct ViewEntry {
    std::string key;        // relative name without extension, '/'-separated ("CAM_FRONT/frame0")
    std::string camera;     // CAMERA/FRAME: the parent folder ("unknown" when none); frame<N>/CAMERA: the stem
    std::string frame;      // the other of the two, "frame<N>" shortened to N
    std::string clip;       // the folders above those two levels ("." when there are none)
    std::string pred_path, gt_path, sky_path, image_path;  // sky / image empty when not asked for
};

struct InputOptions {
    std::string pred, gt, sky_dir, image_dir;
    float png_scale = 0.01f;  // metres per uint16 PNG unit (cm)
};

// Every depth map under PRED (recursively; .npy preferred over .png of the same name) with its
// GT and optional companions. A PRED that is a file pairs with a GT file. dd::Error naming the
// path for a missing GT / sky / image file or an empty PRED.
std::vector<ViewEntry> find_views(const InputOptions& o);

// A depth map (.npy metres, or uint16 .png × png_scale); dd::Error naming the file.
dd::DepthMap load_depth(const std::string& path, float png_scale);

// Sky mask (8-bit image, nonzero = sky) and grey image (RGB → the saver's grey), checked against
// the depth map's size.
std::vector<uint8_t> load_sky(const std::string& path, int width, int height);
std::vector<float> load_gray(const std::string& path, int width, int height);

} // namespace ddeval
