// clip.json: a valid clip read back field by field, and every kind of bad input with its exact
// message "<file>: <JSON path>: <what>".
#include <doctest/doctest.h>

#include <cstring>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "image_test_util.h"
#include "pipeline/clip_json.h"
#include "tensor/error.h"

using namespace dd;
using nlohmann::json;

namespace {

json mat(const std::vector<double>& v, int rows, int cols) {
    json m = json::array();
    for (int r = 0; r < rows; ++r) {
        json row = json::array();
        for (int c = 0; c < cols; ++c) row.push_back(v[size_t(r * cols + c)]);
        m.push_back(row);
    }
    return m;
}

json pose_at(double x) { return mat({1, 0, 0, x, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}, 4, 4); }

// A temp dir with a valid 2-frame x 2-camera clip: PNG images 8x6, KITTI point clouds.
struct Fixture {
    ddtest::TempDir dir{"dd-clip"};
    json clip;
    std::string path;
    Fixture() {
        path = dir / "clip.json";
        std::vector<unsigned char> rgb(8 * 6 * 3);
        for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = (unsigned char)i;
        clip = {{"version", 1}, {"cameras", {"CAM_A", "CAM_B"}}, {"convention", "cam_to_world"},
                {"model", "../models/m.gguf"}, {"_comment", "ignored"}};
        json frames = json::array();
        for (int t = 0; t < 2; ++t) {
            json views = json::array();
            for (int v = 0; v < 2; ++v) {
                const std::string img = "img/" + std::string(v ? "b" : "a") + std::to_string(t) + ".png";
                ddtest::write_png_rgb(dir / img, 8, 6, rgb.data());
                views.push_back({{"image", img}, {"K", mat({8, 0, 4, 0, 8, 3, 0, 0, 1}, 3, 3)}, {"pose", pose_at(t + 0.5 * v)}});
            }
            const std::string pts = "lidar/" + std::to_string(t) + ".bin";
            const float rec[8] = {1, 2, 3, 0, 4, 5, 6, 0};
            ddtest::write_bytes(dir / pts, rec, sizeof rec);
            frames.push_back({{"views", views},
                              {"lidar", {{"points", pts}, {"format", "kitti_bin"}, {"sensor_to_world", pose_at(t)}}}});
        }
        clip["frames"] = frames;
    }
    std::string write(const json& j) const {
        ddtest::write_text(path, j.dump(1));
        return path;
    }
    // Expect load_clip_json on j to fail with "<path>: <msg>".
    void expect(const json& j, const std::string& msg) const {
        write(j);
        CHECK_THROWS_WITH(load_clip_json(path), (path + ": " + msg).c_str());
    }
};

} // namespace

TEST_CASE("clip.json: a valid clip") {
    Fixture f;
    f.clip["frames"][1]["views"][0]["convention"] = "world_to_cam";
    f.clip["frames"][1]["views"][0]["name"] = "custom/name";
    f.clip["frames"][0]["lidar"]["sensor_to_camera"] = {pose_at(0), pose_at(1)};
    f.write(f.clip);
    ClipJsonInfo info;
    const RawClip c = load_clip_json(f.path, ClipLoadOptions{}, &info);
    CHECK(c.frames == 2);
    CHECK(c.views == 2);
    CHECK(c.camera_names == std::vector<std::string>{"CAM_A", "CAM_B"});
    REQUIRE(c.images.size() == 4);
    CHECK(c.images[0].width == 8);
    CHECK(c.images[0].height == 6);
    CHECK(c.images[0].rgb.size() == 8 * 6 * 3);
    CHECK(c.images[0].rgb[5] == 5);
    CHECK(c.images[1].K[2] == 4.0f);
    CHECK(c.images[1].pose[3] == 0.5f);
    CHECK(c.images[0].convention == PoseConvention::CamToWorld);
    CHECK(c.images[2].convention == PoseConvention::WorldToCam);
    CHECK(c.images[0].name == "img/a0");  // the image path without its extension
    CHECK(c.images[3].name == "img/b1");
    CHECK(c.images[2].name == "custom/name");
    REQUIRE(c.lidar.size() == 2);
    CHECK(c.lidar[1].present);
    CHECK(c.lidar[1].xyz == std::vector<float>{1, 2, 3, 4, 5, 6});
    CHECK(c.lidar[1].sensor_to_world[3] == 1.0f);
    CHECK(c.lidar[0].sensor_to_camera.size() == 2);
    CHECK(c.lidar[1].sensor_to_camera.empty());
    CHECK(info.model == f.dir.path.substr(0, f.dir.path.rfind('/')) + "/models/m.gguf");
    CHECK(info.image_rel[3] == "img/b1.png");
    CHECK(info.image_paths[3] == f.dir / "img/b1.png");
    CHECK(info.lidar_paths[0] == f.dir / "lidar/0.bin");

    SUBCASE("without LiDAR (--no-lidar) the LiDAR files are not read") {
        std::filesystem::remove(f.dir / "lidar/0.bin");
        const RawClip n = load_clip_json(f.path, ClipLoadOptions{false}, nullptr);
        CHECK(n.lidar.empty());
    }
    SUBCASE("flat matrices, per-view sparse depth (png16 with scale, npy)") {
        json j = f.clip;
        for (auto& fr : j["frames"]) fr.erase("lidar");
        j["frames"][0]["views"][0]["K"] = {8, 0, 4, 0, 8, 3, 0, 0, 1};
        std::vector<uint16_t> px(8 * 6, 0);
        px[5] = 1500;
        ddtest::write_png16(f.dir / "d/a0.png", 8, 6, px.data());
        std::vector<float> dm(8 * 6, 0.f);
        dm[7] = 2.5f;
        ddtest::write_bytes(f.dir / "d/b1.npy", ddtest::encode_npy<float>({6, 8}, dm));
        j["frames"][0]["views"][0]["sparse_depth"] = {{"path", "d/a0.png"}, {"format", "png16"}, {"scale", 0.01}};
        j["frames"][1]["views"][1]["sparse_depth"] = {{"path", "d/b1.npy"}, {"format", "npy"}};
        f.write(j);
        const RawClip d = load_clip_json(f.path);
        CHECK(d.lidar.empty());
        CHECK(d.images[0].K[2] == 4.0f);
        REQUIRE(d.images[0].sparse_depth.size() == 48);
        CHECK(d.images[0].sparse_depth[5] == doctest::Approx(15.0));
        CHECK(d.images[1].sparse_depth.empty());
        CHECK(d.images[3].sparse_depth[7] == 2.5f);
    }
}

TEST_CASE("clip.json: malformed files") {
    Fixture f;
    CHECK_THROWS_WITH(load_clip_json(f.dir / "none.json"),
                      ("cannot open \"" + (f.dir / "none.json") + "\": No such file or directory").c_str());
    ddtest::write_text(f.path, "{\"version\": 1,\n  \"cameras\": [}");
    CHECK_THROWS_WITH(load_clip_json(f.path),
                      (f.path + ": malformed JSON at line 2, column 15: syntax error while parsing value - unexpected "
                                "'}'; expected '[', '{', or a literal").c_str());
    ddtest::write_text(f.path, "{\"version\": 1,\n \"x\": [1,\n   1e999]}");
    CHECK_THROWS_WITH(load_clip_json(f.path),
                      (f.path + ": malformed JSON at line 3, column 4: number 1e999 is not a finite float32 number").c_str());
    // The same text inside a string earlier in the file is not the number.
    ddtest::write_text(f.path, "{\"_note\": \"1e999 \\\" 1e999\", \"a\": 2,\n \"x\": [1, 1e999]}");
    CHECK_THROWS_WITH(load_clip_json(f.path),
                      (f.path + ": malformed JSON at line 2, column 11: number 1e999 is not a finite float32 number").c_str());
    ddtest::write_text(f.path, "");
    CHECK_THROWS_WITH(load_clip_json(f.path),
                      (f.path + ": malformed JSON at line 1, column 1: syntax error while parsing value - unexpected end "
                                "of input; expected '[', '{', or a literal").c_str());
    f.expect(json::array(), "expected a JSON object at the top level, got array");
}

TEST_CASE("clip.json: top-level fields") {
    Fixture f;
    json j = f.clip;
    j.erase("version");
    f.expect(j, "version: missing");
    j = f.clip;
    j["version"] = 2;
    f.expect(j, "version: unsupported version 2 (this build reads version 1)");
    j["version"] = "1";
    f.expect(j, "version: expected the integer 1, got string");
    j = f.clip;
    j["frame"] = 1;
    f.expect(j, "frame: unknown key (expected one of version, cameras, frames, convention, model; keys starting with _ "
                "are ignored)");
    j = f.clip;
    j["cameras"] = json::array();
    f.expect(j, "cameras: expected a non-empty array of camera names, got an empty array");
    j["cameras"] = {"CAM_A", "CAM_A"};
    f.expect(j, "cameras[1]: camera \"CAM_A\" is listed twice");
    j["cameras"] = {"CAM_A", 3};
    f.expect(j, "cameras[1]: expected a string, got number");
    j = f.clip;
    j.erase("frames");
    f.expect(j, "frames: missing");
    j = f.clip;
    j["frames"] = json::object();
    f.expect(j, "frames: expected a non-empty array of frames, got object");
    j = f.clip;
    j["model"] = "";
    f.expect(j, "model: must not be empty");
}

TEST_CASE("clip.json: views, K, pose, convention, names") {
    Fixture f;
    json j = f.clip;
    j["frames"][1]["views"].erase(1);
    f.expect(j, "frames[1].views: expected 2 views (one per camera), got 1");
    j = f.clip;
    j["frames"][0]["views"][1] = "a.png";
    f.expect(j, "frames[0].views[1]: expected an object, got string");
    j = f.clip;
    j["frames"][0]["views"][1]["pos"] = 1;
    f.expect(j, "frames[0].views[1].pos: unknown key (expected one of image, K, pose, convention, name, sparse_depth; "
                "keys starting with _ are ignored)");
    j = f.clip;
    j["frames"][1]["views"][0].erase("image");
    f.expect(j, "frames[1].views[0].image: missing");
    j = f.clip;
    j["frames"][1]["views"][0].erase("K");
    f.expect(j, "frames[1].views[0].K: missing");
    j = f.clip;
    j["frames"][1]["views"][1]["K"] = {1, 0, 0, 0, 1, 0, 0, 0};
    f.expect(j, "frames[1].views[1].K: expected 3x3 numbers, got 8");
    j["frames"][1]["views"][1]["K"] = {{1, 0, 0}, {0, 1, 0}, {0, 0}};
    f.expect(j, "frames[1].views[1].K: expected 3x3 numbers, got 3 rows of 3, 3, 2");
    j["frames"][1]["views"][1]["K"] = {{1, 0, 0}, {0, "1", 0}, {0, 0, 1}};
    f.expect(j, "frames[1].views[1].K[1][1]: expected a number, got string");
    j["frames"][1]["views"][1]["K"] = {{1, 0, 0}, {0, 1e39, 0}, {0, 0, 1}};
    f.expect(j, "frames[1].views[1].K[1][1]: not a finite float32 number");
    j["frames"][1]["views"][1]["K"] = {{0, 0, 4}, {0, 8, 3}, {0, 0, 1}};
    f.expect(j, "frames[1].views[1].K: fx and fy must be positive, got fx = 0, fy = 8");
    j["frames"][1]["views"][1]["K"] = {{8, 0, 0}, {0, 8, 0}, {4, 3, 1}};
    f.expect(j, "frames[1].views[1].K: expected rows [fx s cx] [0 fy cy] [0 0 1], got second row 0 8 0 and last row 4 3 1");
    j = f.clip;
    j["frames"][0]["views"][0]["pose"] = mat({1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0}, 3, 4);
    f.expect(j, "frames[0].views[0].pose: expected 4x4 numbers, got 3 rows of 4, 4, 4");
    j["frames"][0]["views"][0]["pose"] = mat({1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1}, 4, 4);
    f.expect(j, "frames[0].views[0].pose: the last row must be 0 0 0 1, got 0 0 1 1");
    j["frames"][0]["views"][0]["pose"] = mat({1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1}, 4, 4);
    f.expect(j, "frames[0].views[0].pose: the rotation part is not orthonormal (max |RᵀR − I| = 3)");
    j["frames"][0]["views"][0]["pose"] = mat({1, 0, 0, 0, 0, 1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1}, 4, 4);
    f.expect(j, "frames[0].views[0].pose: the rotation part is a reflection (determinant −1)");
    j["frames"][0]["views"][0]["pose"] = mat({1, 0, 0, 1e38, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}, 4, 4);
    f.expect(j, "frames[0].views[0].pose: the translation (1e+38, 0, 0) is beyond 1e+09 m from the origin (poses are in "
                "metres)");
    j = f.clip;
    j.erase("convention");
    f.expect(j, "frames[0].views[0].convention: missing (\"cam_to_world\" or \"world_to_cam\", here or at the top level)");
    j["frames"][0]["views"][0]["convention"] = "camera_to_world";
    f.expect(j, "frames[0].views[0].convention: expected \"cam_to_world\" or \"world_to_cam\", got \"camera_to_world\"");
    j = f.clip;
    j["frames"][1]["views"][1]["name"] = "img/a0";  // frames[0].views[0]'s default: its image path, no extension
    f.expect(j, "frames[1].views[1]: output name \"img/a0\" is also used by frames[0].views[0] (names must be unique; "
                "set \"name\")");
    j["frames"][1]["views"][1]["name"] = "../up";
    f.expect(j, "frames[1].views[1].name: \"../up\" must be a plain relative path (no \"..\", \".\" or empty parts; it names output files)");
    j["frames"][1]["views"][1]["name"] = "a/./b";
    f.expect(j, "frames[1].views[1].name: \"a/./b\" must be a plain relative path (no \"..\", \".\" or empty parts; it names output files)");
    j["frames"][1]["views"][1]["name"] = std::string("a\0b", 3);
    f.expect(j, "frames[1].views[1].name: contains a NUL character (\\u0000)");
    j = f.clip;
    j["frames"][0]["views"][0]["image"] = std::string("img/a0.png\0.jpg", 15);
    f.expect(j, "frames[0].views[0].image: contains a NUL character (\\u0000)");
    j = f.clip;
    j["frames"][0]["views"][1]["image"] = "img/a0.png";  // one image for two cameras: camera/file name
    {
        ddtest::write_text(f.path, j.dump());
        const RawClip c = load_clip_json(f.path);
        CHECK(c.images[0].name == "img/a0");
        CHECK(c.images[1].name == "CAM_B/a0");
    }
    j = f.clip;
    j["frames"][0]["views"][0]["image"] = f.dir / "img/a0.png";  // absolute: the default is camera/file name
    j["cameras"][0] = "..";
    f.expect(j, "frames[0].views[0]: the default output name \"../a0\" (camera/image file name) is not a plain relative "
                "path; set \"name\"");
}

TEST_CASE("clip.json: image files") {
    Fixture f;
    json j = f.clip;
    j["frames"][1]["views"][1]["image"] = "img/missing.jpg";
    f.expect(j, "frames[1].views[1].image: cannot open \"" + (f.dir / "img/missing.jpg") + "\": No such file or directory");
    ddtest::write_text(f.dir / "img/bad.jpg", "not a jpeg");
    j["frames"][1]["views"][1]["image"] = "img/bad.jpg";
    f.expect(j, "frames[1].views[1].image: " + (f.dir / "img/bad.jpg") +
                    ": not a readable JPEG or PNG image (Image not of any known type, or corrupt)");
    std::vector<unsigned char> rgb(4 * 3 * 3, 9);
    ddtest::write_png_rgb(f.dir / "img/small.png", 4, 3, rgb.data());
    j["frames"][1]["views"][1]["image"] = "img/small.png";
    f.expect(j, "frames[1].views[1].image: 4x3, but camera CAM_B is 8x6 in frames[0] (one camera, one image size)");
}

TEST_CASE("clip.json: LiDAR") {
    Fixture f;
    json j = f.clip;
    j["frames"][1].erase("lidar");
    f.expect(j, "frames[1]: no LiDAR (lidar or per-view sparse_depth), but frames[0] has; give LiDAR for every frame or "
                "for none");
    j = f.clip;
    j["frames"][0].erase("lidar");
    f.expect(j, "frames[0]: no LiDAR (lidar or per-view sparse_depth), but frames[1] has; give LiDAR for every frame or "
                "for none");
    j = f.clip;
    j["frames"][0]["lidar"]["points"] = "lidar/none.bin";
    f.expect(j, "frames[0].lidar.points: cannot open \"" + (f.dir / "lidar/none.bin") + "\": No such file or directory");
    j = f.clip;
    j["frames"][0]["lidar"]["format"] = "nuscenes_pcd_bin";
    f.expect(j, "frames[0].lidar.points: " + (f.dir / "lidar/0.bin") +
                    ": size 32 bytes is not a multiple of the 20-byte nuscenes_pcd_bin record (5 float32 per point)");
    j["frames"][0]["lidar"]["format"] = "pcd";
    f.expect(j, "frames[0].lidar.format: expected \"nuscenes_pcd_bin\", \"kitti_bin\", \"ply\" or \"npy\", got \"pcd\"");
    j = f.clip;
    j["frames"][0]["lidar"].erase("sensor_to_world");
    f.expect(j, "frames[0].lidar.sensor_to_world: missing");
    j = f.clip;
    j["frames"][0]["lidar"]["sensor_to_world"][2][3] = "x";
    f.expect(j, "frames[0].lidar.sensor_to_world[2][3]: expected a number, got string");
    j = f.clip;
    j["frames"][0]["lidar"]["sensor_to_camera"] = {pose_at(0)};
    f.expect(j, "frames[0].lidar.sensor_to_camera: expected 2 4x4 matrices (one per camera), got 1");
    j = f.clip;
    j["frames"][0]["lidar"]["intensity"] = true;
    f.expect(j, "frames[0].lidar.intensity: unknown key (expected one of points, format, sensor_to_world, "
                "sensor_to_camera; keys starting with _ are ignored)");
    j = f.clip;
    j["frames"][0]["views"][0]["sparse_depth"] = {{"path", "d.npy"}, {"format", "npy"}};
    f.expect(j, "frames[0]: has both lidar and per-view sparse_depth; give one of them");

    // Per-view sparse depth maps.
    j = f.clip;
    for (auto& fr : j["frames"]) fr.erase("lidar");
    j["frames"][1]["views"][0]["sparse_depth"] = {{"path", "d.png"}, {"format", "png16"}, {"scale", 0.001}};
    f.expect(j, "frames[0]: no LiDAR (lidar or per-view sparse_depth), but frames[1] has; give LiDAR for every frame or "
                "for none");
    j["frames"][0]["views"][0]["sparse_depth"] = {{"path", "d.png"}, {"format", "png16"}, {"scale", 0.001}};
    j["frames"][1]["views"][0]["sparse_depth"].erase("scale");
    f.expect(j, "frames[1].views[0].sparse_depth.scale: missing (metres per PNG unit, e.g. 0.001)");
    j["frames"][1]["views"][0]["sparse_depth"] = {{"path", "d.png"}, {"format", "png8"}};
    f.expect(j, "frames[1].views[0].sparse_depth.format: expected \"png16\" or \"npy\", got \"png8\"");
    j["frames"][1]["views"][0]["sparse_depth"] = {{"path", "d.png"}, {"format", "npy"}, {"scale", -1}};
    f.expect(j, "frames[1].views[0].sparse_depth.scale: must be positive, got -1");
    j["frames"][1]["views"][0]["sparse_depth"] = {{"path", "d.npy"}, {"format", "npy"}};
    f.expect(j, "frames[0].views[0].sparse_depth.path: cannot open \"" + (f.dir / "d.png") + "\": No such file or directory");
    const std::vector<uint16_t> px(4 * 4, 0);
    ddtest::write_png16(f.dir / "d.png", 4, 4, px.data());
    f.expect(j, "frames[0].views[0].sparse_depth.path: depth map is 4x4, but the image is 8x6 (they must match)");
}
