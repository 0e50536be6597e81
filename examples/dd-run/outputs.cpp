#include "outputs.h"

#include <algorithm>
#include <cmath>

#include "pipeline/atomic_file.h"
#include "pipeline/cloud_render.h"
#include "pipeline/metrics.h"
#include "pipeline/metrics_summary.h"
#include "pipeline/output_writers.h"
#include "pipeline/ply_writer.h"

namespace {

nlohmann::json map_stats(const float* d, const uint8_t* sky, size_t n) {
    double sum = 0;
    float lo = INFINITY, hi = -INFINITY;
    size_t count = 0;
    for (size_t i = 0; i < n; ++i) {
        if (sky && sky[i]) continue;
        lo = std::min(lo, d[i]);
        hi = std::max(hi, d[i]);
        sum += d[i];
        ++count;
    }
    if (!count) return nullptr;
    return {{"min", lo}, {"max", hi}, {"mean", sum / double(count)}, {"pixels", count}};
}

} // namespace

nlohmann::json write_clip_outputs(const std::string& out, const dd_result* r, const RunContext& ctx) {
    int T = 0, V = 0, H = 0, W = 0;
    dd_result_size(r, &T, &V, &H, &W);
    const size_t hw = size_t(H) * size_t(W);
    const char* modes[] = {"auto", "drivingdepth", "da3-roe", "da3"};
    nlohmann::json views = nlohmann::json::array();
    std::vector<dd::MetricRecord> records;
    std::vector<dd::CloudView> clouds;
    for (int s = 0; s < T * V; ++s) {
        const int t = s / V, v = s % V;
        const std::string& stem = ctx.raw->images[size_t(s)].name;  // clip.json "name" (unique)
        dd::ViewMaps maps;
        maps.width = W;
        maps.height = H;
        maps.depth = dd_result_depth(r, s);
        maps.sky_mask = dd_result_sky_mask(r, s);
        maps.pix_scale = dd_result_pix_confidence(r, s) ? dd_result_pix_scale(r, s) : nullptr;
        maps.confidence = dd_result_pix_confidence(r, s);
        const dd::ViewFiles files = dd::write_view_outputs(out, stem, maps);

        // The paper's metrics against the input LiDAR (pipeline.md §11).
        std::optional<dd::ViewMetrics> metrics;
        if (const float* lidar = dd_result_lidar_depth(r, s)) {
            const auto gray = dd::gray_from_rgb01(dd::rgb01_from_rgb8(dd_result_image(r, s), hw).data(), hw);
            metrics = dd::view_metrics(maps.depth, lidar, maps.sky_mask, gray.data(), W, H);
        }
        const std::string cam = size_t(v) < ctx.raw->camera_names.size() ? ctx.raw->camera_names[size_t(v)] : std::to_string(v);
        records.push_back({cam, std::to_string(t), metrics});
        nlohmann::json jv = {{"index", s}, {"frame", t}, {"view", v}, {"camera", cam},
                             {"image", ctx.info && size_t(s) < ctx.info->image_rel.size() ? ctx.info->image_rel[size_t(s)] : ""},
                             {"depth", files.depth_png}, {"depth_npy", files.depth_npy}, {"depth_vis", files.depth_vis},
                             {"sky_mask", files.sky_mask},
                             {"depth_stats", map_stats(maps.depth, maps.sky_mask, hw)},
                             {"metrics", dd::metrics_to_json(metrics)}};
        if (maps.pix_scale) {
            jv["pix_scale"] = files.pix_scale;
            jv["pix_scale_vis"] = files.pix_scale_vis;
            jv["confidence"] = files.confidence;
            jv["pix_scale_stats"] = map_stats(maps.pix_scale, nullptr, hw);
        }
        jv["intrinsic"] = std::vector<float>(dd_result_intrinsics(r, s), dd_result_intrinsics(r, s) + 9);
        jv["extrinsic_w2c"] = std::vector<float>(dd_result_world_to_cam(r, s), dd_result_world_to_cam(r, s) + 16);
        views.push_back(jv);

        dd::CloudView cv;
        cv.width = W;
        cv.height = H;
        cv.depth = maps.depth;
        cv.rgb = dd_result_image(r, s);
        cv.sky_mask = maps.sky_mask;
        std::copy(dd_result_intrinsics(r, s), dd_result_intrinsics(r, s) + 9, cv.K.begin());
        std::copy(dd_result_world_to_cam(r, s), dd_result_world_to_cam(r, s) + 16, cv.w2c.begin());
        clouds.push_back(cv);
    }
    const size_t points = dd::write_depth_point_cloud_ply(out + "/points.ply", clouds);
    dd::write_bird_eye_png(out + "/points_bev.png", clouds);
    std::vector<dd::LidarSweep> sweeps;
    for (const dd::RawLidar& l : ctx.raw->lidar)
        if (l.present) sweeps.push_back({l.xyz.data(), l.xyz.size() / 3, l.sensor_to_world});
    size_t lidar_points = 0;
    if (!sweeps.empty()) lidar_points = dd::write_lidar_ply(out + "/lidar.ply", sweeps);

    nlohmann::json stages = nlohmann::json::object();
    for (int i = 0; i < dd_result_stage_count(r); ++i) stages[dd_result_stage_name(r, i)] = dd_result_stage_seconds(r, i);
    const dd::MetricsSummary summary = dd::summarize_metrics(records);
    nlohmann::json j = {
        {"clip", ctx.info ? ctx.info->path : ""},
        {"model", {{"path", ctx.model_path}, {"name", ctx.model.name}, {"weight_type", ctx.model.weight_type},
                   {"parameters", ctx.model.n_parameters}, {"has_adapter", bool(ctx.model.has_adapter)}}},
        {"backend", ctx.backend},
        {"threads", ctx.threads},
        {"mode", modes[dd_result_mode(r)]},
        {"mode_reason", dd_result_mode_reason(r)},
        {"frames", T}, {"views", V}, {"width", W}, {"height", H},
        {"scale_factor", dd_result_scale(r)},
        {"sky_depth", dd_result_sky_depth(r)},
        {"seconds", dd_result_seconds(r)},
        {"stage_seconds", stages},
        {"peak_activation_bytes", dd_result_peak_bytes(r)},
        {"point_cloud", {{"file", "points.ply"}, {"points", points}, {"bird_eye_view", "points_bev.png"}}},
        {"metrics_reference", "input LiDAR (pipeline.md §11)"},
        {"metrics_avg", dd::average_to_json(summary.all)},
        {"per_camera_metrics", dd::groups_to_json(summary.per_camera)},
        {"per_frame_idx_metrics", dd::groups_to_json(summary.per_frame)},
        {"samples", views},
    };
    if (!sweeps.empty()) j["lidar_cloud"] = {{"file", "lidar.ply"}, {"points", lidar_points}};
    const std::string text = j.dump(1);
    dd::write_file_atomic(out + "/summary.json", text.data(), text.size());
    return j;
}
