// clip.json (version 1, docs/clip-json.md, docs/clip.schema.json): a clip of T frames × V cameras
// described on disk — images, K, poses with an explicit convention, LiDAR as point clouds with a
// sensor pose or as per-view sparse depth maps — read into a RawClip. Paths are relative to the
// clip.json file. Every bad input is one dd::Error "<clip.json>: <JSON path>: <what>", e.g.
// "clips/a.json: frames[1].views[2].K: expected 3x3 numbers, got 8".
#pragma once
#include <string>
#include <vector>

#include "pipeline/clip.h"

namespace dd {

constexpr int kClipJsonVersion = 1;

struct ClipLoadOptions {
    bool lidar = true;  // false: ignore every LiDAR entry and file (dd-run --no-lidar)
};

// What the file says beyond the RawClip (for the runner's outputs and model choice).
struct ClipJsonInfo {
    std::string path;                      // the clip.json, as given
    std::string model;                     // "model" resolved against the clip.json; empty if absent
    std::vector<std::string> image_rel;    // S image paths as written (frame-major)
    std::vector<std::string> image_paths;  // S image paths resolved
    std::vector<std::string> lidar_paths;  // per frame: the point cloud resolved, empty where none
    std::vector<std::string> sparse_depth_paths;  // S: the view's sparse depth map resolved, empty where none
};

RawClip load_clip_json(const std::string& path);
RawClip load_clip_json(const std::string& path, const ClipLoadOptions& options, ClipJsonInfo* info);

} // namespace dd
