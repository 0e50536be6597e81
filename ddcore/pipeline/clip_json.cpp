#include "pipeline/clip_json.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "pipeline/file_util.h"
#include "pipeline/geometry.h"
#include "pipeline/image_io.h"
#include "pipeline/lidar_io.h"
#include "tensor/error.h"

namespace dd {

namespace {

using nlohmann::json;

std::string child(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }
std::string index(const std::string& path, size_t i) { return path + "[" + std::to_string(i) + "]"; }

// Error reporting for one file: "<file>: <JSON path>: <what>".
struct Ctx {
    std::string file;
    [[noreturn]] void err(const std::string& path, const std::string& what) const {
        if (path.empty()) fail("%s: %s", file.c_str(), what.c_str());
        fail("%s: %s: %s", file.c_str(), path.c_str(), what.c_str());
    }
    // Runs f; a dd::Error from it (a reader's message, which names the data file) gets the JSON path.
    template <class F> auto wrap(const std::string& path, F&& f) const -> decltype(f()) {
        try {
            return f();
        } catch (const Error& e) {
            err(path, e.what());
        }
    }
};

void check_keys(const Ctx& c, const json& obj, const std::string& path, const std::vector<std::string>& allowed) {
    for (auto it = obj.begin(); it != obj.end(); ++it) {
        const std::string& k = it.key();
        if (!k.empty() && k[0] == '_') continue;  // user annotations
        bool ok = false;
        for (const std::string& a : allowed) ok |= a == k;
        if (ok) continue;
        std::string list;
        for (const std::string& a : allowed) list += (list.empty() ? "" : ", ") + a;
        c.err(child(path, k), "unknown key (expected one of " + list + "; keys starting with _ are ignored)");
    }
}

const json& object_at(const Ctx& c, const json& j, const std::string& path) {
    if (!j.is_object()) c.err(path, std::string("expected an object, got ") + j.type_name());
    return j;
}

const json& need(const Ctx& c, const json& obj, const std::string& path, const char* key) {
    const auto it = obj.find(key);
    if (it == obj.end()) c.err(child(path, key), "missing");
    return *it;
}

const json* optional(const json& obj, const char* key) {
    const auto it = obj.find(key);
    return it == obj.end() ? nullptr : &*it;
}

std::string get_string(const Ctx& c, const json& j, const std::string& path) {
    if (!j.is_string()) c.err(path, std::string("expected a string, got ") + j.type_name());
    const std::string s = j.get<std::string>();
    if (s.empty()) c.err(path, "must not be empty");
    // A NUL would silently cut a path short (and names output files).
    if (s.find('\0') != std::string::npos) c.err(path, "contains a NUL character (\\u0000)");
    return s;
}

double get_number(const Ctx& c, const json& j, const std::string& path) {
    if (!j.is_number()) c.err(path, std::string("expected a number, got ") + j.type_name());
    const double v = j.get<double>();
    if (!std::isfinite(v) || !std::isfinite(float(v))) c.err(path, "not a finite float32 number");
    return v;
}

// rows x cols numbers, as rows ([[..], [..]]) or flat row-major; returned row-major.
std::vector<double> get_matrix(const Ctx& c, const json& j, const std::string& path, int rows, int cols) {
    const std::string want = std::to_string(rows) + "x" + std::to_string(cols) + " numbers";
    if (!j.is_array()) c.err(path, "expected " + want + ", got " + j.type_name());
    std::vector<double> m;
    if (!j.empty() && j[0].is_array()) {
        std::string got;
        bool ok = j.size() == size_t(rows);
        for (size_t r = 0; r < j.size(); ++r) {
            if (!j[r].is_array()) c.err(index(path, r), std::string("expected a row of numbers, got ") + j[r].type_name());
            got += (r ? ", " : "") + std::to_string(j[r].size());
            ok &= j[r].size() == size_t(cols);
        }
        if (!ok) c.err(path, "expected " + want + ", got " + std::to_string(j.size()) + " rows of " + got);
        for (size_t r = 0; r < j.size(); ++r)
            for (size_t k = 0; k < j[r].size(); ++k) m.push_back(get_number(c, j[r][k], index(index(path, r), k)));
        return m;
    }
    if (j.size() != size_t(rows) * cols) c.err(path, "expected " + want + ", got " + std::to_string(j.size()));
    for (size_t k = 0; k < j.size(); ++k) m.push_back(get_number(c, j[k], index(path, k)));
    return m;
}

Mat4 get_pose(const Ctx& c, const json& j, const std::string& path) {
    const std::vector<double> m = get_matrix(c, j, path, 4, 4);
    Mat4 p;
    for (int i = 0; i < 16; ++i) p[i] = float(m[i]);
    const std::string why = pose_problem(p);
    if (!why.empty()) c.err(path, why);
    return p;
}

bool get_convention(const Ctx& c, const json& j, const std::string& path, PoseConvention* out) {
    const std::string s = get_string(c, j, path);
    if (s == "cam_to_world") *out = PoseConvention::CamToWorld;
    else if (s == "world_to_cam") *out = PoseConvention::WorldToCam;
    else c.err(path, "expected \"cam_to_world\" or \"world_to_cam\", got \"" + s + "\"");
    return true;
}

// Everything about one view that the JSON says, before any file is read.
struct ViewSpec {
    std::string path;  // JSON path of the view
    std::string image_rel, image;
    std::string depth_path;  // resolved; empty: none
    DepthFormat depth_format = DepthFormat::Npy;
    float depth_scale = 1;
};

struct LidarSpec {
    bool present = false;
    std::string path;  // JSON path of the lidar object
    std::string file;
    PointFormat format = PointFormat::NuscenesPcdBin;
};

// An output name is a relative path of plain components: no "..", ".", empty part or backslash.
bool safe_name(const std::string& n) {
    const std::filesystem::path p(n);
    if (n.empty() || p.is_absolute() || n.find('\\') != std::string::npos) return false;
    for (const auto& part : p)
        if (part == ".." || part == "." || part.empty()) return false;
    return true;
}

// Where `lit` first stands as a number token of the JSON text, outside any string and not
// part of a longer token (a name like "1e400" must not be taken for the number); npos if nowhere.
size_t find_number_token(const std::string& text, const std::string& lit) {
    auto delimits = [](char ch) { return std::strchr(" \t\r\n,:[]{}", ch) != nullptr; };
    bool in_string = false;
    for (size_t i = 0; i < text.size(); ++i) {
        const char ch = text[i];
        if (in_string) {
            if (ch == '\\') ++i;
            else if (ch == '"') in_string = false;
        } else if (ch == '"') {
            in_string = true;
        } else if ((i == 0 || delimits(text[i - 1])) && text.compare(i, lit.size(), lit) == 0 &&
                   (i + lit.size() == text.size() || delimits(text[i + lit.size()]))) {
            return i;
        }
    }
    return std::string::npos;
}

} // namespace

RawClip load_clip_json(const std::string& path) { return load_clip_json(path, ClipLoadOptions{}, nullptr); }

RawClip load_clip_json(const std::string& path, const ClipLoadOptions& options, ClipJsonInfo* info) {
    const Ctx c{path};
    const std::vector<uint8_t> bytes = read_file_bytes(path);
    json root;
    try {
        root = json::parse(bytes.begin(), bytes.end());
    } catch (const json::parse_error& e) {
        // nlohmann's text is "[json.exception.parse_error.101] parse error at line L, column C: why".
        std::string what = e.what();
        const size_t at = what.find("parse error at ");
        if (at != std::string::npos) what = what.substr(at + 15);
        else if (what.find("] ") != std::string::npos) what = what.substr(what.find("] ") + 2);
        c.err("", "malformed JSON at " + what);
    } catch (const json::exception& e) {
        // Number overflow (e.g. 1e999) carries no position: find the literal ourselves.
        std::string what = e.what();
        const size_t q1 = what.find('\''), q2 = q1 == std::string::npos ? q1 : what.find('\'', q1 + 1);
        if (q2 != std::string::npos) {
            const std::string lit = what.substr(q1 + 1, q2 - q1 - 1);
            const std::string text(bytes.begin(), bytes.end());
            const size_t p = find_number_token(text, lit);
            if (p != std::string::npos) {
                size_t line = 1, col = 1;
                for (size_t i = 0; i < p; ++i) text[i] == '\n' ? (++line, col = 1) : ++col;
                c.err("", strfmt("malformed JSON at line %zu, column %zu: number %s is not a finite float32 number",
                                 line, col, lit.c_str()));
            }
        }
        c.err("", "malformed JSON: " + what);
    }
    if (!root.is_object()) c.err("", std::string("expected a JSON object at the top level, got ") + root.type_name());
    check_keys(c, root, "", {"version", "cameras", "frames", "convention", "model"});

    const json& ver = need(c, root, "", "version");
    if (!ver.is_number_integer()) c.err("version", std::string("expected the integer 1, got ") + ver.type_name());
    if (ver.get<int64_t>() != kClipJsonVersion)
        c.err("version", strfmt("unsupported version %lld (this build reads version %d)", (long long)ver.get<int64_t>(),
                                kClipJsonVersion));

    const json& cams = need(c, root, "", "cameras");
    if (!cams.is_array() || cams.empty())
        c.err("cameras", std::string("expected a non-empty array of camera names, got ") +
                             (cams.is_array() ? "an empty array" : cams.type_name()));
    RawClip clip;
    std::set<std::string> cam_seen;
    for (size_t v = 0; v < cams.size(); ++v) {
        const std::string n = get_string(c, cams[v], index("cameras", v));
        if (!cam_seen.insert(n).second) c.err(index("cameras", v), "camera \"" + n + "\" is listed twice");
        clip.camera_names.push_back(n);
    }
    const int V = int(cams.size());

    bool have_default = false;
    PoseConvention default_conv = PoseConvention::CamToWorld;
    if (const json* j = optional(root, "convention")) have_default = get_convention(c, *j, "convention", &default_conv);
    std::string model;
    if (const json* j = optional(root, "model")) model = resolve_relative(path, get_string(c, *j, "model"));

    const json& frames = need(c, root, "", "frames");
    if (!frames.is_array() || frames.empty())
        c.err("frames", std::string("expected a non-empty array of frames, got ") +
                            (frames.is_array() ? "an empty array" : frames.type_name()));
    const int T = int(frames.size());
    clip.frames = T;
    clip.views = V;
    clip.images.resize(size_t(T) * V);
    std::vector<ViewSpec> specs(size_t(T) * V);
    std::vector<LidarSpec> lidar(T);
    std::vector<bool> frame_has_lidar(T, false);
    std::map<std::string, std::string> names;  // output name -> JSON path of its view

    for (int t = 0; t < T; ++t) {
        const std::string fp = index("frames", size_t(t));
        const json& fr = object_at(c, frames[size_t(t)], fp);
        check_keys(c, fr, fp, {"views", "lidar"});
        const json& views = need(c, fr, fp, "views");
        if (!views.is_array()) c.err(child(fp, "views"), std::string("expected an array, got ") + views.type_name());
        if (views.size() != size_t(V))
            c.err(child(fp, "views"), strfmt("expected %d views (one per camera), got %zu", V, views.size()));
        for (int v = 0; v < V; ++v) {
            const std::string vp = index(child(fp, "views"), size_t(v));
            const json& vj = object_at(c, views[size_t(v)], vp);
            check_keys(c, vj, vp, {"image", "K", "pose", "convention", "name", "sparse_depth"});
            RawView& rv = clip.images[size_t(t) * V + v];
            ViewSpec& sp = specs[size_t(t) * V + v];
            sp.path = vp;
            sp.image_rel = get_string(c, need(c, vj, vp, "image"), child(vp, "image"));
            sp.image = resolve_relative(path, sp.image_rel);

            const std::vector<double> K = get_matrix(c, need(c, vj, vp, "K"), child(vp, "K"), 3, 3);
            for (int i = 0; i < 9; ++i) rv.K[i] = float(K[i]);
            const std::string kwhy = intrinsics_problem(rv.K);
            if (!kwhy.empty()) c.err(child(vp, "K"), kwhy);
            rv.pose = get_pose(c, need(c, vj, vp, "pose"), child(vp, "pose"));
            if (const json* j = optional(vj, "convention")) get_convention(c, *j, child(vp, "convention"), &rv.convention);
            else if (have_default) rv.convention = default_conv;
            else c.err(child(vp, "convention"), "missing (\"cam_to_world\" or \"world_to_cam\", here or at the top level)");

            if (const json* j = optional(vj, "name")) {
                rv.name = get_string(c, *j, child(vp, "name"));
                if (!safe_name(rv.name))
                    c.err(child(vp, "name"), "\"" + rv.name + "\" must be a plain relative path (no \"..\", \".\" or empty parts; it names output files)");
            } else {
                // The image path without its extension, as upstream's saver names outputs; an
                // absolute or "../" path, or one image used by several views, gives camera/file
                // name instead.
                const std::filesystem::path img(sp.image_rel);
                rv.name = (img.parent_path() / img.stem()).string();
                if (!safe_name(rv.name) || names.count(rv.name)) rv.name = clip.camera_names[size_t(v)] + "/" + img.stem().string();
                if (!safe_name(rv.name))
                    c.err(vp, "the default output name \"" + rv.name +
                                  "\" (camera/image file name) is not a plain relative path; set \"name\"");
            }
            const auto [it, fresh] = names.emplace(rv.name, vp);
            if (!fresh)
                c.err(vp, "output name \"" + rv.name + "\" is also used by " + it->second +
                              " (names must be unique; set \"name\")");

            if (const json* j = optional(vj, "sparse_depth")) {
                const std::string dp = child(vp, "sparse_depth");
                object_at(c, *j, dp);
                check_keys(c, *j, dp, {"path", "format", "scale"});
                const std::string rel = get_string(c, need(c, *j, dp, "path"), child(dp, "path"));
                const std::string fmt = get_string(c, need(c, *j, dp, "format"), child(dp, "format"));
                if (!depth_format_from_name(fmt, &sp.depth_format))
                    c.err(child(dp, "format"), "expected \"png16\" or \"npy\", got \"" + fmt + "\"");
                if (const json* s = optional(*j, "scale")) sp.depth_scale = float(get_number(c, *s, child(dp, "scale")));
                else if (sp.depth_format == DepthFormat::Png16) c.err(child(dp, "scale"), "missing (metres per PNG unit, e.g. 0.001)");
                if (!(sp.depth_scale > 0)) c.err(child(dp, "scale"), strfmt("must be positive, got %g", sp.depth_scale));
                if (options.lidar) sp.depth_path = resolve_relative(path, rel);
                frame_has_lidar[t] = true;
            }
        }
        if (const json* j = optional(fr, "lidar")) {
            const std::string lp = child(fp, "lidar");
            object_at(c, *j, lp);
            check_keys(c, *j, lp, {"points", "format", "sensor_to_world", "sensor_to_camera"});
            if (frame_has_lidar[t])
                c.err(fp, "has both lidar and per-view sparse_depth; give one of them");
            LidarSpec& ls = lidar[t];
            ls.path = lp;
            const std::string rel = get_string(c, need(c, *j, lp, "points"), child(lp, "points"));
            const std::string fmt = get_string(c, need(c, *j, lp, "format"), child(lp, "format"));
            if (!point_format_from_name(fmt, &ls.format))
                c.err(child(lp, "format"),
                      "expected \"nuscenes_pcd_bin\", \"kitti_bin\", \"ply\" or \"npy\", got \"" + fmt + "\"");
            RawLidar rl;
            rl.sensor_to_world = get_pose(c, need(c, *j, lp, "sensor_to_world"), child(lp, "sensor_to_world"));
            if (const json* s = optional(*j, "sensor_to_camera")) {
                const std::string sp = child(lp, "sensor_to_camera");
                if (!s->is_array() || s->size() != size_t(V))
                    c.err(sp, strfmt("expected %d 4x4 matrices (one per camera), got %s", V,
                                     s->is_array() ? std::to_string(s->size()).c_str() : s->type_name()));
                for (int v = 0; v < V; ++v) rl.sensor_to_camera.push_back(get_pose(c, (*s)[size_t(v)], index(sp, size_t(v))));
            }
            ls.present = true;
            ls.file = resolve_relative(path, rel);
            frame_has_lidar[t] = true;
            if (options.lidar) {
                if (clip.lidar.empty()) clip.lidar.resize(T);
                clip.lidar[t] = std::move(rl);
            }
        }
    }
    for (int t = 0; t < T; ++t)
        if (frame_has_lidar[t] != frame_has_lidar[0]) {
            const int with = frame_has_lidar[0] ? 0 : t, without = frame_has_lidar[0] ? t : 0;
            c.err(index("frames", size_t(without)),
                  strfmt("no LiDAR (lidar or per-view sparse_depth), but frames[%d] has; give LiDAR for every frame or "
                         "for none", with));
        }

    // Files: images first (in parallel; the first failing view is reported), then LiDAR.
    const int S = T * V;
    std::vector<std::string> errors(S);
#pragma omp parallel for schedule(dynamic, 1)
    for (int s = 0; s < S; ++s) {
        try {
            Image8 img = load_image_rgb8(specs[s].image);
            RawView& rv = clip.images[s];
            rv.width = img.width;
            rv.height = img.height;
            rv.rgb = std::move(img.rgb);
        } catch (const Error& e) {
            errors[s] = e.what();
        }
    }
    for (int s = 0; s < S; ++s)
        if (!errors[s].empty()) c.err(child(specs[s].path, "image"), errors[s]);
    for (int s = V; s < S; ++s) {
        const RawView& a = clip.images[s % V];
        const RawView& b = clip.images[s];
        if (a.width != b.width || a.height != b.height)
            c.err(child(specs[s].path, "image"),
                  strfmt("%dx%d, but camera %s is %dx%d in frames[0] (one camera, one image size)", b.width, b.height,
                         clip.camera_names[s % V].c_str(), a.width, a.height));
    }
    if (options.lidar) {
        for (int s = 0; s < S; ++s) {
            const ViewSpec& sp = specs[s];
            if (sp.depth_path.empty()) continue;
            const std::string dp = child(child(sp.path, "sparse_depth"), "path");
            DepthMap m = c.wrap(dp, [&] { return read_depth_map(sp.depth_path, sp.depth_format, sp.depth_scale); });
            RawView& rv = clip.images[s];
            if (m.width != rv.width || m.height != rv.height)
                c.err(dp, strfmt("depth map is %dx%d, but the image is %dx%d (they must match)", m.width, m.height,
                                 rv.width, rv.height));
            rv.sparse_depth = std::move(m.depth);
        }
        for (int t = 0; t < T; ++t) {
            if (!lidar[t].present) continue;
            clip.lidar[t].xyz = c.wrap(child(lidar[t].path, "points"), [&] { return read_points(lidar[t].file, lidar[t].format); });
            clip.lidar[t].present = true;
        }
    }

    if (info) {
        info->path = path;
        info->model = model;
        info->image_rel.clear();
        info->image_paths.clear();
        info->sparse_depth_paths.clear();
        for (const ViewSpec& sp : specs) {
            info->image_rel.push_back(sp.image_rel);
            info->image_paths.push_back(sp.image);
            info->sparse_depth_paths.push_back(sp.depth_path);
        }
        info->lidar_paths.assign(T, "");
        if (options.lidar)
            for (int t = 0; t < T; ++t)
                if (lidar[t].present) info->lidar_paths[t] = lidar[t].file;
    }
    return clip;
}

} // namespace dd
