// dd-eval PRED GT: scores predicted depth against ground truth (dense GT or LiDAR) with the paper's
// metrics exactly as the upstream saver computes them (pipeline.md §11), per view, camera, frame
// and clip, optionally after ROE alignment per clip or per view and with a depth cap.
// Exit 0 on success, 2 on bad input or usage, 1 on an unexpected failure. See docs/dd-eval.md.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli_args.h"
#include "eval_inputs.h"
#include "pipeline/atomic_file.h"
#include "pipeline/eval_protocol.h"
#include "pipeline/metrics.h"
#include "pipeline/metrics_summary.h"
#include "tensor/error.h"

using namespace dd;
using ddeval::ViewEntry;

namespace {

struct Options {
    ddeval::InputOptions in;
    EvalOptions eval;
    std::string json_out, csv_out;
    bool per_view = false, quiet = false;
};

void usage(FILE* f) {
    std::fputs(
        "usage: dd-eval PRED GT [--align none|clip|view] [--cap 80] [--trunc 1] [--sky DIR] [--images DIR]\n"
        "               [--png-scale 0.01] [--json OUT] [--csv OUT] [--per-view] [--quiet]\n"
        "Scores predicted depth against ground truth with the paper's metrics (AbsRel, delta1, delta0.5,\n"
        "AbsIn02, and with --images Spearman, EdgeCR, RevEdgeCR) as the upstream code computes them.\n"
        "  PRED, GT      directories of per-view depth maps with matching relative names: float32 .npy in\n"
        "                metres or uint16 PNG (x png-scale metres, default cm); 0 = no ground truth.\n"
        "                dd-run writes OUT/depth/<view>.npy. Two files score a single view.\n"
        "  --align       none (default), clip (one truncated-L1 scale per clip: multi-view protocol) or\n"
        "                view (one per view: mono protocol)\n"
        "  --cap M       score only ground truth below M metres, clamp predictions to M (default 80; 0 = off)\n"
        "  --trunc M     per-pixel loss cap of the alignment fit, metres (default 1)\n"
        "  --sky DIR     sky masks (8-bit PNG, nonzero = sky, e.g. dd-run's OUT/sky_mask), excluded\n"
        "  --images DIR  RGB images (PNG/JPEG) at the depth maps' size, for the gradient metrics\n"
        "  --json OUT, --csv OUT   also write the results there\n"
        "  --per-view    print every view in the table (always in JSON / CSV)\n"
        "Views named CAMERA/FRAME or frame<N>/CAMERA (dd-run's layouts) group by camera and frame (frame<N>\n"
        "-> N); the folders above those two levels name the clip.\n",
        f);
}

struct ViewResult {
    ViewEntry entry;
    ScaleFit fit;
    std::optional<ViewMetrics> metrics;
};

std::string fmt(double v, const char* f) {
    if (std::isnan(v)) return "-";
    char b[64];
    std::snprintf(b, sizeof b, f, v);
    return b;
}
std::string fmt(const std::optional<double>& v, const char* f) { return v ? fmt(*v, f) : "-"; }

struct Row {
    std::string scope, name;
    std::optional<MetricsAverage> m;
    std::optional<double> scale;
};

Row view_row(const ViewResult& r, bool show_scale) {
    Row row{"view", r.entry.key, std::nullopt, std::nullopt};
    if (r.metrics) {
        std::vector<const ViewMetrics*> one = {&*r.metrics};
        row.m = average_metrics(one);
    }
    if (show_scale) row.scale = r.fit.scale;
    return row;
}

void print_table(const std::vector<Row>& rows, bool gradients) {
    std::printf("%-6s %-28s %5s %10s %8s %9s %11s %10s", "scope", "name", "views", "pixels", "AbsRel", "delta1(%)",
                "delta0.5(%)", "AbsIn02(%)");
    if (gradients) std::printf(" %9s %8s %9s", "Spearman", "EdgeCR", "RevEdgeCR");
    std::printf(" %9s\n", "scale");
    for (const Row& r : rows) {
        std::printf("%-6s %-28s ", r.scope.c_str(), r.name.c_str());
        if (!r.m) {
            std::printf("%5d %10s %8s %9s %11s %10s", 0, "-", "-", "-", "-", "-");
            if (gradients) std::printf(" %9s %8s %9s", "-", "-", "-");
        } else {
            std::printf("%5lld %10lld %8s %9s %11s %10s", (long long)r.m->n_samples, (long long)r.m->n_pixels,
                        fmt(r.m->absrel, "%.4f").c_str(), fmt(r.m->delta1, "%.2f").c_str(),
                        fmt(r.m->delta05, "%.2f").c_str(), fmt(r.m->absin02, "%.2f").c_str());
            if (gradients)
                std::printf(" %9s %8s %9s", fmt(r.m->spearman, "%.4f").c_str(), fmt(r.m->edge_cr, "%.3f").c_str(),
                            fmt(r.m->rev_edge_cr, "%.3f").c_str());
        }
        std::printf(" %9s\n", r.scale ? fmt(*r.scale, "%.5f").c_str() : "");
    }
}

std::string csv_num(double v) {
    if (std::isnan(v)) return "";
    char b[64];
    std::snprintf(b, sizeof b, "%.10g", v);
    return b;
}
std::string csv_num(const std::optional<double>& v) { return v ? csv_num(*v) : ""; }

std::string csv_field(const std::string& s) {
    if (s.find_first_of(",\"\n") == std::string::npos) return s;
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
}

std::string to_csv(const std::vector<Row>& rows) {
    std::string out = "scope,name,n_samples,n_pixels,absrel,delta1,delta0.5,absin02,spearman,edge_cr,rev_edge_cr,scale\n";
    for (const Row& r : rows) {
        out += r.scope + "," + csv_field(r.name) + ",";
        if (r.m) {
            out += std::to_string(r.m->n_samples) + "," + std::to_string(r.m->n_pixels) + "," + csv_num(r.m->absrel) +
                   "," + csv_num(r.m->delta1) + "," + csv_num(r.m->delta05) + "," + csv_num(r.m->absin02) + "," +
                   csv_num(r.m->spearman) + "," + csv_num(r.m->edge_cr) + "," + csv_num(r.m->rev_edge_cr) + ",";
        } else {
            out += "0,0,,,,,,,,";
        }
        out += (r.scale ? csv_num(*r.scale) : "") + "\n";
    }
    return out;
}

int run(const Options& o) {
    const std::vector<ViewEntry> views = ddeval::find_views(o.in);

    // Views grouped by clip (sorted keys keep a clip's views together in order).
    std::map<std::string, std::vector<size_t>> clips;
    for (size_t i = 0; i < views.size(); ++i) clips[views[i].clip].push_back(i);

    std::vector<ViewResult> results(views.size());
    std::map<std::string, ScaleFit> clip_fit;
    for (const auto& [clip, members] : clips) {
        struct Loaded {
            DepthMap pred, gt;
            std::vector<uint8_t> sky;
        };
        std::vector<Loaded> maps(members.size());
        for (size_t k = 0; k < members.size(); ++k) {
            const ViewEntry& v = views[members[k]];
            Loaded& l = maps[k];
            l.pred = ddeval::load_depth(v.pred_path, o.in.png_scale);
            l.gt = ddeval::load_depth(v.gt_path, o.in.png_scale);
            if (l.gt.width != l.pred.width || l.gt.height != l.pred.height)
                fail("%s: ground truth is %dx%d, the prediction %s is %dx%d (width x height)", v.gt_path.c_str(),
                     l.gt.width, l.gt.height, v.pred_path.c_str(), l.pred.width, l.pred.height);
            if (!v.sky_path.empty()) l.sky = ddeval::load_sky(v.sky_path, l.pred.width, l.pred.height);
        }
        auto eval_view = [&](size_t k) {
            const Loaded& l = maps[k];
            return EvalView{l.pred.depth.data(), l.gt.depth.data(), l.sky.empty() ? nullptr : l.sky.data(),
                            l.pred.depth.size()};
        };
        ScaleFit group_fit;
        if (o.eval.align == AlignMode::Clip) {
            std::vector<EvalView> all;
            for (size_t k = 0; k < members.size(); ++k) all.push_back(eval_view(k));
            group_fit = fit_eval_scale(all, o.eval);
            clip_fit[clip] = group_fit;
        }
        for (size_t k = 0; k < members.size(); ++k) {
            ViewResult& r = results[members[k]];
            r.entry = views[members[k]];
            const EvalView ev = eval_view(k);
            r.fit = o.eval.align == AlignMode::View ? fit_eval_scale({ev}, o.eval) : group_fit;
            const EvalArrays a = prepare_eval_view(ev, r.fit.scale, o.eval);
            const int w = maps[k].pred.width, h = maps[k].pred.height;
            std::vector<float> gray;
            if (!r.entry.image_path.empty()) gray = ddeval::load_gray(r.entry.image_path, w, h);
            // Depth metrics on the capped arrays, gradient metrics on the aligned (uncapped) prediction.
            r.metrics = view_metrics(a.pred_capped.data(), a.gt_capped.data(), ev.sky, nullptr, w, h);
            if (r.metrics && !gray.empty()) {
                r.metrics->has_gradient = true;
                r.metrics->gradient = gradient_metrics(a.pred_aligned.data(), gray.data(), ev.sky, w, h);
            }
        }
    }

    // Aggregates.
    std::vector<MetricRecord> records;
    std::vector<std::string> clip_labels;
    for (const ViewResult& r : results) {
        records.push_back({r.entry.camera, r.entry.frame, r.metrics});
        clip_labels.push_back(r.entry.clip);
    }
    const MetricsSummary s = summarize_metrics(records);
    const MetricGroups per_clip = group_metrics(records, clip_labels);
    const bool gradients = !o.in.image_dir.empty();
    const bool aligned = o.eval.align != AlignMode::None;

    std::vector<Row> rows;
    for (const ViewResult& r : results) rows.push_back(view_row(r, aligned));
    std::vector<Row> summary_rows;
    for (const auto& [k, m] : s.per_camera) summary_rows.push_back({"camera", k, m, std::nullopt});
    for (const auto& [k, m] : s.per_frame) summary_rows.push_back({"frame", k, m, std::nullopt});
    for (const auto& [k, m] : per_clip) {
        std::optional<double> sc;
        if (o.eval.align == AlignMode::Clip) sc = clip_fit[k].scale;
        summary_rows.push_back({"clip", k, m, sc});
    }
    summary_rows.push_back({"all", "ALL", s.all, std::nullopt});

    size_t with_gt = 0;
    for (const ViewResult& r : results) with_gt += r.metrics.has_value();
    if (!o.quiet) {
        std::printf("dd-eval: %zu views (%zu with valid ground truth), align %s, cap %s\n", results.size(), with_gt,
                    align_mode_name(o.eval.align), o.eval.cap > 0 ? (fmt(o.eval.cap, "%g") + " m").c_str() : "off");
        std::vector<Row> table = o.per_view ? rows : std::vector<Row>{};
        table.insert(table.end(), summary_rows.begin(), summary_rows.end());
        print_table(table, gradients);
        if (with_gt == 0) std::printf("dd-eval: no view has a valid ground-truth pixel; nothing was scored\n");
    }

    if (!o.json_out.empty()) {
        nlohmann::json j;
        j["pred"] = o.in.pred;
        j["gt"] = o.in.gt;
        j["align"] = align_mode_name(o.eval.align);
        j["cap"] = o.eval.cap > 0 ? nlohmann::json(o.eval.cap) : nlohmann::json(nullptr);
        j["truncation"] = o.eval.truncation;
        j["total_samples"] = results.size();
        j["metrics_avg"] = average_to_json(s.all);
        j["per_camera_metrics"] = groups_to_json(s.per_camera);
        j["per_frame_idx_metrics"] = groups_to_json(s.per_frame);
        j["per_clip_metrics"] = groups_to_json(per_clip);
        if (o.eval.align == AlignMode::Clip) {
            nlohmann::json scales = nlohmann::json::object();
            for (const auto& [k, f] : clip_fit) scales[k] = {{"scale", f.scale}, {"n_fit", f.n_fit}};
            j["clip_scales"] = scales;
        }
        nlohmann::json samples = nlohmann::json::array();
        for (const ViewResult& r : results) {
            nlohmann::json v = {{"view", r.entry.key},         {"camera", r.entry.camera}, {"frame", r.entry.frame},
                                {"clip", r.entry.clip},        {"pred_path", r.entry.pred_path},
                                {"gt_path", r.entry.gt_path},  {"metrics", metrics_to_json(r.metrics)}};
            if (aligned) v["scale"] = r.fit.scale, v["n_fit"] = r.fit.n_fit;
            samples.push_back(v);
        }
        j["samples"] = samples;
        const std::string text = j.dump(2) + "\n";
        write_file_atomic(o.json_out, text.data(), text.size());
    }
    if (!o.csv_out.empty()) {
        std::vector<Row> all = rows;
        all.insert(all.end(), summary_rows.begin(), summary_rows.end());
        const std::string text = to_csv(all);
        write_file_atomic(o.csv_out, text.data(), text.size());
    }
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    Options o;
    std::vector<std::string> positional;
    dd::cli::Args args("dd-eval", argc, argv, " (see dd-eval --help)");
    while (args.next()) {
        const std::string& a = args.arg();
        if (a == "--help" || a == "-h") {
            usage(stdout);
            return 0;
        } else if (a == "--align") {
            const std::string v = args.value();
            if (!align_mode_from_name(v, &o.eval.align)) args.fail("--align must be none, clip or view, got '" + v + "'");
        } else if (a == "--cap") {
            const std::string v = args.value();
            if (!cli::parse_float(v, &o.eval.cap) || o.eval.cap < 0) args.fail("--cap must be a number >= 0 (metres), got '" + v + "'");
        } else if (a == "--trunc") {
            const std::string v = args.value();
            if (!cli::parse_float(v, &o.eval.truncation) || !(o.eval.truncation > 0))
                args.fail("--trunc must be a positive number (metres), got '" + v + "'");
        } else if (a == "--png-scale") {
            const std::string v = args.value();
            if (!cli::parse_float(v, &o.in.png_scale) || !(o.in.png_scale > 0))
                args.fail("--png-scale must be a positive number (metres per unit), got '" + v + "'");
        } else if (a == "--sky") {
            o.in.sky_dir = args.value();
        } else if (a == "--images") {
            o.in.image_dir = args.value();
        } else if (a == "--json") {
            o.json_out = args.value();
        } else if (a == "--csv") {
            o.csv_out = args.value();
        } else if (a == "--per-view") {
            o.per_view = true;
        } else if (a == "--quiet") {
            o.quiet = true;
        } else if (args.is_option()) {
            args.fail("unknown option '" + a + "'");
        } else {
            positional.push_back(a);
        }
    }
    if (positional.size() != 2) args.fail("expected PRED and GT, got " + std::to_string(positional.size()) + " paths");
    o.in.pred = positional[0], o.in.gt = positional[1];
    try {
        return run(o);
    } catch (const Error& e) {
        std::fprintf(stderr, "dd-eval: %s\n", e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "dd-eval: internal error: %s\n", e.what());
        return 1;
    }
}
