// Writes a small seed corpus for fuzz_clip: valid clip.json files over the scratch files the
// fuzzer provides (a.png, d.png, p.bin), one per way of giving poses and LiDAR, so the fuzzer
// starts inside the format.
#include <string>

#include "fuzz/seed_writer.h"

namespace {

const char* kK = "[[8, 0, 4], [0, 8, 2], [0, 0, 1]]";
const char* kPose = "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]";

std::string view(const std::string& extra = "") {
    return std::string("{\"image\": \"a.png\", \"K\": ") + kK + ", \"pose\": " + kPose + extra + "}";
}

} // namespace

int main(int argc, char** argv) {
    const std::string dir = seed_dir(argc, argv);
    write_seed(dir + "/no_lidar.json", "{\"version\": 1, \"cameras\": [\"A\", \"B\"], \"convention\": \"cam_to_world\", "
                                "\"frames\": [{\"views\": [" + view() + ", " + view() + "]}]}");
    write_seed(dir + "/points.json",
        "{\"version\": 1, \"cameras\": [\"A\"], \"convention\": \"world_to_cam\", \"frames\": [{\"views\": [" + view() +
            "], \"lidar\": {\"points\": \"p.bin\", \"format\": \"kitti_bin\", \"sensor_to_world\": " + kPose + "}}]}");
    write_seed(dir + "/depth_map.json",
        "{\"version\": 1, \"cameras\": [\"A\"], \"frames\": [{\"views\": [" +
            view(", \"convention\": \"cam_to_world\", \"name\": \"A/x\", "
                 "\"sparse_depth\": {\"path\": \"d.png\", \"format\": \"png16\", \"scale\": 0.001}") +
            "]}, {\"views\": [" + view(", \"convention\": \"cam_to_world\", \"_note\": 1, "
                                       "\"sparse_depth\": {\"path\": \"d.png\", \"format\": \"png16\", \"scale\": 0.001}") +
            "]}]}");
    return 0;
}
