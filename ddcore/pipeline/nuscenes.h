// nuScenes → clip.json (pipeline.md §1, §4.1, §5.2): reads the devkit's JSON tables directly and
// writes one clip.json per window of consecutive key frames, as the reference's
// NuScenesMultiViewDataset builds its clips.
#pragma once
#include <string>
#include <vector>

namespace dd {

struct NuscenesOptions {
    std::string version = "v1.0-mini";  // table folder under DATAROOT
    std::string scene;                   // only this scene (by name); empty: all
    int num_frames = 4;
    int stride = 1;    // step between clip starts
    int interval = 1;  // step between frames inside a clip
    std::vector<std::string> cameras = {"CAM_FRONT_LEFT", "CAM_FRONT", "CAM_FRONT_RIGHT",
                                        "CAM_BACK_RIGHT", "CAM_BACK", "CAM_BACK_LEFT"};  // ring order
};

// One clip: the scene and the sample tokens of its frames.
struct NuscenesClip {
    std::string scene_name;
    int start = 0;  // index of the first frame among the scene's key frames
    std::vector<std::string> samples;
};

struct NuscenesResult {
    std::vector<std::string> files;  // clip.json files written, in order
    int scenes = 0;                  // scenes considered
    int short_scenes = 0;            // skipped: fewer than num_frames samples
    int incomplete_clips = 0;        // skipped: a frame lacks LIDAR_TOP or a camera
};

// Writes DIR/<scene name>_<start, 3 digits>.json for every clip (created atomically: temporary
// name, then rename). Paths inside are relative to DIR. dd::Error naming the table file and the
// record for missing or malformed tables.
NuscenesResult write_nuscenes_clips(const std::string& dataroot, const std::string& out_dir,
                                    const NuscenesOptions& options = {});

} // namespace dd
