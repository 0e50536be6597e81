// A clip as the pipeline sees it: T frames × V cameras (frame-major image order s = t·V + v,
// camera order = ring order), first as the user describes it (any image size, poses in either
// convention, LiDAR as points or per-view depth maps), then preprocessed to the model's input.
#pragma once
#include <array>
#include <string>
#include <vector>

namespace dd {

enum class PoseConvention { CamToWorld, WorldToCam };

// One camera image with its calibration, as given (any size, RGB8, row-major HWC).
struct RawView {
    int width = 0, height = 0;
    std::vector<unsigned char> rgb;   // width·height·3
    std::array<float, 9> K{};         // pixel intrinsics of this image size, row-major
    std::array<float, 16> pose{};     // 4×4 row-major, OpenCV camera axes
    PoseConvention convention = PoseConvention::CamToWorld;
    std::string name;                 // for messages and output names (e.g. "CAM_FRONT/frame0")
    // Optional per-view sparse depth at the image's own size (metres, 0 = none); used when the
    // frame has no point cloud.
    std::vector<float> sparse_depth;
};

// One frame's LiDAR sweep: points (x, y, z) in the sensor frame + the sensor→world pose.
struct RawLidar {
    std::vector<float> xyz;           // 3·N
    std::array<float, 16> sensor_to_world{};  // row-major 4×4
    bool present = false;
    // Optional, one per view: the sensor→camera transform to project with instead of
    // w2c·sensor_to_world. dd-nuscenes sets it because the reference ignores the ego motion
    // between the LiDAR and each camera's timestamp (pipeline.md §5.2; docs/clip-json.md).
    std::vector<std::array<float, 16>> sensor_to_camera;
};

struct RawClip {
    int frames = 0, views = 0;
    std::vector<RawView> images;      // frames·views, frame-major
    std::vector<RawLidar> lidar;      // frames (may be empty: no LiDAR)
    std::vector<std::string> camera_names;  // views
};

// The network's inputs at resolution W × H (see pipeline.md §2–6).
struct ClipData {
    int T = 0, V = 0, H = 0, W = 0;
    std::vector<float> images;        // (S, 3, H, W) ImageNet-normalised
    std::vector<unsigned char> rgb8;  // (S, H, W, 3) the resized uint8 images (outputs, metrics)
    std::vector<float> w2c;           // S·16 clip-normalised world→camera (§4)
    std::vector<float> w2c_absolute;  // S·16 before normalisation
    std::vector<float> K;             // S·9 intrinsics scaled to W × H
    std::vector<float> sparse_depth;  // S·H·W LiDAR depth in metres (0 = none); empty: no LiDAR
    int S() const { return T * V; }
    bool has_lidar() const { return !sparse_depth.empty(); }
};

} // namespace dd
