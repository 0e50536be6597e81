#include "pipeline/nuscenes.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>

#include "pipeline/atomic_file.h"
#include "pipeline/file_util.h"
#include "pipeline/geometry.h"
#include "tensor/error.h"

namespace dd {

namespace {

using nlohmann::json;
namespace fs = std::filesystem;

// One devkit table: a JSON array of records keyed by "token".
struct Table {
    std::string file;
    json rows;
    std::map<std::string, size_t> by_token;

    const json& get(const std::string& token, const std::string& who) const {
        const auto it = by_token.find(token);
        if (it == by_token.end()) fail("%s: no record with token \"%s\" (referenced by %s)", file.c_str(), token.c_str(), who.c_str());
        return rows[it->second];
    }
    std::string str(size_t i, const char* key) const {
        const json& r = rows[i];
        const auto it = r.find(key);
        if (it == r.end() || !it->is_string()) fail("%s: [%zu].%s: expected a string", file.c_str(), i, key);
        return it->get<std::string>();
    }
};

Table load_table(const std::string& dir, const std::string& name) {
    Table t;
    t.file = (fs::path(dir) / (name + ".json")).string();
    const std::vector<uint8_t> bytes = read_file_bytes(t.file);
    try {
        t.rows = json::parse(bytes.begin(), bytes.end());
    } catch (const json::exception& e) {
        fail("%s: malformed JSON (%s)", t.file.c_str(), e.what());
    }
    if (!t.rows.is_array()) fail("%s: expected a JSON array of records", t.file.c_str());
    for (size_t i = 0; i < t.rows.size(); ++i) {
        if (!t.rows[i].is_object()) fail("%s: [%zu]: expected an object", t.file.c_str(), i);
        t.by_token[t.str(i, "token")] = i;
    }
    return t;
}

std::vector<double> numbers(const Table& t, const json& rec, const char* key, size_t n) {
    const auto it = rec.find(key);
    const std::string tok = rec.value("token", std::string("?"));
    if (it == rec.end() || !it->is_array() || it->size() != n)
        fail("%s: record \"%s\": %s: expected %zu numbers", t.file.c_str(), tok.c_str(), key, n);
    std::vector<double> v;
    for (const json& x : *it) {
        if (!x.is_number()) fail("%s: record \"%s\": %s: expected %zu numbers", t.file.c_str(), tok.c_str(), key, n);
        v.push_back(x.get<double>());
    }
    return v;
}

// translation + rotation (w, x, y, z) of a calibrated_sensor or ego_pose record.
Mat4d record_transform(const Table& t, const json& rec) {
    const std::vector<double> tr = numbers(t, rec, "translation", 3), q = numbers(t, rec, "rotation", 4);
    return transform_from_quaternion({tr[0], tr[1], tr[2]}, {q[0], q[1], q[2], q[3]},
                                     t.file + ": record \"" + rec.value("token", std::string("?")) + "\"");
}

Mat4d rigid_inverse_d(const Mat4d& m) {
    Mat4d r = identity4d();
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) r[i * 4 + j] = m[j * 4 + i];
    for (int i = 0; i < 3; ++i) r[i * 4 + 3] = -(r[i * 4] * m[3] + r[i * 4 + 1] * m[7] + r[i * 4 + 2] * m[11]);
    return r;
}

json matrix_json(const Mat4d& m) {
    json rows = json::array();
    for (int r = 0; r < 4; ++r) rows.push_back({m[r * 4], m[r * 4 + 1], m[r * 4 + 2], m[r * 4 + 3]});
    return rows;
}

std::string relative_to(const std::string& target, const std::string& dir) {
    std::error_code ec;
    const fs::path rel = fs::relative(fs::absolute(target), fs::absolute(dir), ec);
    return ec || rel.empty() ? fs::absolute(target).string() : rel.generic_string();
}

// JSON with arrays of numbers on one line (matrix rows stay readable), objects indented.
void pretty(const json& j, int indent, std::string& out) {
    const std::string pad(size_t(indent) * 2, ' '), pad2(size_t(indent + 1) * 2, ' ');
    if (j.is_object()) {
        if (j.empty()) { out += "{}"; return; }
        out += "{\n";
        size_t k = 0;
        for (auto it = j.begin(); it != j.end(); ++it, ++k) {
            out += pad2 + json(it.key()).dump() + ": ";
            pretty(it.value(), indent + 1, out);
            out += k + 1 < j.size() ? ",\n" : "\n";
        }
        out += pad + "}";
    } else if (j.is_array()) {
        const bool flat = std::all_of(j.begin(), j.end(), [](const json& e) { return e.is_primitive(); });
        if (flat) { out += j.dump(-1, ' ', false, json::error_handler_t::strict); return; }
        out += "[\n";
        for (size_t k = 0; k < j.size(); ++k) {
            out += pad2;
            pretty(j[k], indent + 1, out);
            out += k + 1 < j.size() ? ",\n" : "\n";
        }
        out += pad + "]";
    } else {
        out += j.dump();
    }
}

NuscenesResult write_clips(const std::string& dataroot, const std::string& out_dir, const NuscenesOptions& opt) {
    if (opt.num_frames < 1 || opt.stride < 1 || opt.interval < 1)
        fail("nuScenes: num_frames, stride and interval must be >= 1");
    const std::string dir = (fs::path(dataroot) / opt.version).string();
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
        fail("%s: no such directory (DATAROOT must contain the table folder of --version %s)", dir.c_str(),
             opt.version.c_str());
    const Table scene = load_table(dir, "scene"), sample = load_table(dir, "sample"),
                sample_data = load_table(dir, "sample_data"), calib = load_table(dir, "calibrated_sensor"),
                ego = load_table(dir, "ego_pose"), sensor = load_table(dir, "sensor");

    // sample['data'][channel] as the devkit builds it: key frames only, later records win.
    std::map<std::string, std::map<std::string, size_t>> data_of;
    for (size_t i = 0; i < sample_data.rows.size(); ++i) {
        const json& r = sample_data.rows[i];
        const auto kf = r.find("is_key_frame");
        if (kf == r.end() || !kf->is_boolean() || !kf->get<bool>()) continue;
        const std::string who = sample_data.file + ": [" + std::to_string(i) + "]";
        const json& cs = calib.get(sample_data.str(i, "calibrated_sensor_token"), who);
        const json& sn = sensor.get(cs.value("sensor_token", std::string()), calib.file + ": record \"" + cs.value("token", std::string()) + "\"");
        const std::string channel = sn.value("channel", std::string());
        data_of[sample_data.str(i, "sample_token")][channel] = i;
    }

    // Clip list (§1): scene order, key frames by next pointers, windows of num_frames.
    const int span = (opt.num_frames - 1) * opt.interval + 1;
    std::vector<NuscenesClip> clips;
    NuscenesResult res;
    bool found_scene = opt.scene.empty();
    for (size_t si = 0; si < scene.rows.size(); ++si) {
        const std::string name = scene.str(si, "name");
        if (!opt.scene.empty() && name != opt.scene) continue;
        found_scene = true;
        ++res.scenes;
        std::vector<std::string> tokens;
        std::string tok = scene.str(si, "first_sample_token");
        while (!tok.empty()) {
            if (tokens.size() > sample.rows.size()) fail("%s: the next pointers of scene %s form a cycle", sample.file.c_str(), name.c_str());
            tokens.push_back(tok);
            const json& s = sample.get(tok, scene.file + ": scene " + name);
            tok = s.value("next", std::string());
        }
        if (int(tokens.size()) < opt.num_frames) {
            ++res.short_scenes;
            continue;
        }
        for (int start = 0; start + span <= int(tokens.size()); start += opt.stride) {
            NuscenesClip c{name, start, {}};
            bool complete = true;
            for (int k = 0; k < opt.num_frames; ++k) {
                const std::string& st = tokens[size_t(start + k * opt.interval)];
                c.samples.push_back(st);
                const auto it = data_of.find(st);
                complete &= it != data_of.end() && it->second.count("LIDAR_TOP") != 0;
                for (const std::string& cam : opt.cameras) complete &= it != data_of.end() && it->second.count(cam) != 0;
            }
            if (complete) clips.push_back(c);
            else ++res.incomplete_clips;
        }
    }
    if (!found_scene) {
        std::string names;
        for (size_t si = 0; si < scene.rows.size() && si < 12; ++si) names += (si ? ", " : "") + scene.str(si, "name");
        fail("%s: no scene named \"%s\" (scenes: %s%s)", scene.file.c_str(), opt.scene.c_str(), names.c_str(),
             scene.rows.size() > 12 ? ", ..." : "");
    }

    fs::create_directories(out_dir, ec);
    if (ec) fail("cannot create \"%s\": %s", out_dir.c_str(), ec.message().c_str());
    for (const NuscenesClip& c : clips) {
        json frames = json::array();
        for (const std::string& st : c.samples) {
            const std::map<std::string, size_t>& data = data_of.at(st);
            auto sd_parts = [&](size_t i, Mat4d* sensor_to_ego, Mat4d* ego_to_world, const json** cs_out) {
                const std::string who = sample_data.file + ": [" + std::to_string(i) + "]";
                const json& cs = calib.get(sample_data.str(i, "calibrated_sensor_token"), who);
                const json& ep = ego.get(sample_data.str(i, "ego_pose_token"), who);
                *sensor_to_ego = record_transform(calib, cs);
                *ego_to_world = record_transform(ego, ep);
                if (cs_out) *cs_out = &cs;
            };
            const size_t li = data.at("LIDAR_TOP");
            Mat4d lidar_to_ego, lidar_ego_to_world;
            sd_parts(li, &lidar_to_ego, &lidar_ego_to_world, nullptr);

            json views = json::array(), to_cam = json::array();
            for (const std::string& cam : opt.cameras) {
                const size_t ci = data.at(cam);
                Mat4d cam_to_ego, ego_to_world;
                const json* cs = nullptr;
                sd_parts(ci, &cam_to_ego, &ego_to_world, &cs);
                const auto K = cs->find("camera_intrinsic");
                if (K == cs->end() || !K->is_array() || K->size() != 3)
                    fail("%s: record \"%s\": camera_intrinsic: expected a 3x3 matrix", calib.file.c_str(),
                         cs->value("token", std::string()).c_str());
                const std::string file = sample_data.str(ci, "filename");
                json v;
                v["image"] = relative_to((fs::path(dataroot) / file).string(), out_dir);
                v["K"] = *K;
                v["pose"] = matrix_json(mul(ego_to_world, cam_to_ego));  // §4.1, the camera's own ego pose
                v["name"] = fs::path(file).replace_extension().generic_string();
                v["_sample_data_token"] = sample_data.rows[ci].value("token", std::string());
                views.push_back(v);
                // §5.2: LiDAR → ego → camera with no ego motion in between.
                to_cam.push_back(matrix_json(mul(rigid_inverse_d(cam_to_ego), lidar_to_ego)));
            }
            json lidar;
            lidar["points"] = relative_to((fs::path(dataroot) / sample_data.str(li, "filename")).string(), out_dir);
            lidar["format"] = "nuscenes_pcd_bin";
            lidar["sensor_to_world"] = matrix_json(mul(lidar_ego_to_world, lidar_to_ego));
            lidar["sensor_to_camera"] = to_cam;
            frames.push_back({{"_sample_token", st}, {"views", views}, {"lidar", lidar}});
        }
        json clip;
        clip["version"] = 1;
        clip["_source"] = {{"dataset", "nuscenes"}, {"version", opt.version}, {"scene", c.scene_name}, {"start", c.start}};
        clip["cameras"] = opt.cameras;
        clip["convention"] = "cam_to_world";
        clip["frames"] = frames;
        char stem[32];
        std::snprintf(stem, sizeof stem, "_%03d.json", c.start);
        const std::string path = (fs::path(out_dir) / (c.scene_name + stem)).string();
        std::string text;
        pretty(clip, 0, text);
        const std::string file = text + "\n";
        write_file_atomic(path, file.data(), file.size());
        res.files.push_back(path);
    }
    return res;
}

} // namespace

NuscenesResult write_nuscenes_clips(const std::string& dataroot, const std::string& out_dir,
                                    const NuscenesOptions& options) {
    try {
        return write_clips(dataroot, out_dir, options);
    } catch (const json::exception& e) {
        // A field of an unexpected type somewhere in the tables (nlohmann's accessors throw).
        fail("nuScenes tables under %s/%s: unexpected content (%s)", dataroot.c_str(), options.version.c_str(), e.what());
    }
}

} // namespace dd
