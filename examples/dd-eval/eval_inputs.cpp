#include "eval_inputs.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <system_error>

#include "pipeline/image_io.h"
#include "pipeline/metrics.h"
#include "tensor/error.h"

namespace fs = std::filesystem;
using dd::fail;

namespace ddeval {

namespace {

bool is_depth_ext(const std::string& e) { return e == ".npy" || e == ".png"; }

std::string join(const std::string& dir, const std::string& rel) { return (fs::path(dir) / rel).generic_string(); }

// First of dir/key + each extension that exists, else "".
std::string find_with(const std::string& dir, const std::string& key, std::initializer_list<const char*> exts) {
    for (const char* e : exts) {
        const std::string p = join(dir, key + e);
        std::error_code ec;
        if (fs::is_regular_file(p, ec)) return p;
    }
    return "";
}

// "frame<N>" → "N"; anything else unchanged.
bool frame_number(const std::string& s, std::string* out) {
    if (s.size() <= 5 || s.compare(0, 5, "frame") != 0 ||
        !std::all_of(s.begin() + 5, s.end(), [](char c) { return c >= '0' && c <= '9'; }))
        return false;
    *out = s.substr(5);
    return true;
}

// Camera / frame / clip from the key: CAMERA/FRAME (upstream: camera = parent folder), or dd-run's
// fallback layout frame<N>/CAMERA; the clip is whatever lies above those two levels.
void describe(ViewEntry& v) {
    const fs::path k(v.key);
    const std::string stem = k.filename().generic_string();
    const fs::path parent = k.parent_path();
    const std::string folder = parent.filename().generic_string();
    std::string n;
    if (frame_number(folder, &n)) {
        v.frame = n, v.camera = stem;
    } else {
        v.camera = parent.empty() ? "unknown" : folder;
        v.frame = frame_number(stem, &n) ? n : stem;
    }
    const fs::path above = parent.parent_path();
    v.clip = above.empty() ? "." : above.generic_string();
}

void require_dir(const std::string& dir, const char* what) {
    std::error_code ec;
    if (!fs::exists(dir, ec)) fail("%s: %s does not exist", dir.c_str(), what);
    if (!fs::is_directory(dir, ec)) fail("%s: %s must be a directory", dir.c_str(), what);
}

} // namespace

std::vector<ViewEntry> find_views(const InputOptions& o) {
    std::error_code ec;
    if (!fs::exists(o.pred, ec)) fail("%s: prediction path does not exist", o.pred.c_str());
    if (!fs::exists(o.gt, ec)) fail("%s: ground-truth path does not exist", o.gt.c_str());
    if (!o.sky_dir.empty()) require_dir(o.sky_dir, "--sky");
    if (!o.image_dir.empty()) require_dir(o.image_dir, "--images");

    std::vector<ViewEntry> views;
    if (fs::is_regular_file(o.pred, ec)) {  // one view: PRED and GT are files
        if (!fs::is_regular_file(o.gt, ec))
            fail("%s: the prediction is a file, so the ground truth must be a file too", o.gt.c_str());
        ViewEntry v;
        v.key = fs::path(o.pred).stem().generic_string();
        v.pred_path = o.pred, v.gt_path = o.gt;
        views.push_back(v);
    } else {
        if (!fs::is_directory(o.gt, ec))
            fail("%s: the prediction is a directory, so the ground truth must be one too", o.gt.c_str());
        std::map<std::string, std::string> found;  // key → path; sorted keys, .npy wins over .png
        for (fs::recursive_directory_iterator it(o.pred, fs::directory_options::follow_directory_symlink, ec), end;
             it != end; it.increment(ec)) {
            if (ec) fail("%s: cannot list (%s)", o.pred.c_str(), ec.message().c_str());
            if (!it->is_regular_file(ec)) continue;
            const fs::path rel = fs::relative(it->path(), o.pred, ec);
            const std::string ext = rel.extension().string();
            if (!is_depth_ext(ext) || rel.filename().string()[0] == '.') continue;
            const std::string key = (rel.parent_path() / rel.stem()).generic_string();
            auto [pos, fresh] = found.try_emplace(key, it->path().generic_string());
            if (!fresh && ext == ".npy") pos->second = it->path().generic_string();
        }
        if (ec) fail("%s: cannot list (%s)", o.pred.c_str(), ec.message().c_str());
        if (found.empty()) fail("%s: no depth maps (.npy or .png) found", o.pred.c_str());
        for (const auto& [key, path] : found) {
            ViewEntry v;
            v.key = key, v.pred_path = path;
            v.gt_path = find_with(o.gt, key, {".npy", ".png"});
            if (v.gt_path.empty())
                fail("%s: missing (no .npy or .png ground truth for view %s)", join(o.gt, key).c_str(), key.c_str());
            views.push_back(v);
        }
    }
    for (ViewEntry& v : views) {
        describe(v);
        if (!o.sky_dir.empty()) {
            v.sky_path = find_with(o.sky_dir, v.key, {".png"});
            if (v.sky_path.empty())
                fail("%s.png: missing (sky mask for view %s)", join(o.sky_dir, v.key).c_str(), v.key.c_str());
        }
        if (!o.image_dir.empty()) {
            v.image_path = find_with(o.image_dir, v.key, {".png", ".jpg", ".jpeg", ".JPG", ".JPEG", ".PNG"});
            if (v.image_path.empty())
                fail("%s: missing (no .png or .jpg image for view %s)", join(o.image_dir, v.key).c_str(), v.key.c_str());
        }
    }
    return views;
}

dd::DepthMap load_depth(const std::string& path, float png_scale) {
    const std::string ext = fs::path(path).extension().string();
    if (ext == ".npy") return dd::read_depth_map(path, dd::DepthFormat::Npy, 1.0f);
    if (ext == ".png") return dd::read_depth_map(path, dd::DepthFormat::Png16, png_scale);
    fail("%s: expected a .npy or .png depth map", path.c_str());
}

namespace {
void check_size(const std::string& path, const char* what, int w, int h, int width, int height) {
    if (w != width || h != height)
        fail("%s: %s is %dx%d, the depth map is %dx%d (width x height)", path.c_str(), what, w, h, width, height);
}
} // namespace

std::vector<uint8_t> load_sky(const std::string& path, int width, int height) {
    const dd::Image8 img = dd::load_image_rgb8(path);
    check_size(path, "the sky mask", img.width, img.height, width, height);
    std::vector<uint8_t> sky(size_t(width) * height);
    for (size_t i = 0; i < sky.size(); ++i) sky[i] = img.rgb[3 * i] != 0;
    return sky;
}

std::vector<float> load_gray(const std::string& path, int width, int height) {
    const dd::Image8 img = dd::load_image_rgb8(path);
    check_size(path, "the image", img.width, img.height, width, height);
    const size_t n = size_t(width) * height;
    const std::vector<float> rgb01 = dd::rgb01_from_rgb8(img.rgb.data(), n);
    return dd::gray_from_rgb01(rgb01.data(), n);
}

} // namespace ddeval
