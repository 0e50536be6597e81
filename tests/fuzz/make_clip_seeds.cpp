// Writes a small seed corpus for fuzz_clip: valid clip.json files over the scratch files the
// fuzzer provides (a.png, d.png, p.bin), one per way of giving poses and LiDAR, so the fuzzer
// starts inside the format.
#include <cstdio>
#include <string>

namespace {

void put(const std::string& path, const std::string& text) {
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) {
        std::perror(path.c_str());
        return;
    }
    std::fwrite(text.data(), 1, text.size(), f);
    std::fclose(f);
}

const char* kK = "[[8, 0, 4], [0, 8, 2], [0, 0, 1]]";
const char* kPose = "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]";

std::string view(const std::string& extra = "") {
    return std::string("{\"image\": \"a.png\", \"K\": ") + kK + ", \"pose\": " + kPose + extra + "}";
}

} // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: make_clip_seeds DIR\n");
        return 2;
    }
    const std::string dir = argv[1];
    put(dir + "/no_lidar.json", "{\"version\": 1, \"cameras\": [\"A\", \"B\"], \"convention\": \"cam_to_world\", "
                                "\"frames\": [{\"views\": [" + view() + ", " + view() + "]}]}");
    put(dir + "/points.json",
        "{\"version\": 1, \"cameras\": [\"A\"], \"convention\": \"world_to_cam\", \"frames\": [{\"views\": [" + view() +
            "], \"lidar\": {\"points\": \"p.bin\", \"format\": \"kitti_bin\", \"sensor_to_world\": " + kPose + "}}]}");
    put(dir + "/depth_map.json",
        "{\"version\": 1, \"cameras\": [\"A\"], \"frames\": [{\"views\": [" +
            view(", \"convention\": \"cam_to_world\", \"name\": \"A/x\", "
                 "\"sparse_depth\": {\"path\": \"d.png\", \"format\": \"png16\", \"scale\": 0.001}") +
            "]}, {\"views\": [" + view(", \"convention\": \"cam_to_world\", \"_note\": 1, "
                                       "\"sparse_depth\": {\"path\": \"d.png\", \"format\": \"png16\", \"scale\": 0.001}") +
            "]}]}");
    return 0;
}
