#include "tensor/fp_strict.h"

#include "pipeline/metrics_summary.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>

#include <nlohmann/json.hpp>

#include "pipeline/numpy_sum.h"

namespace dd {

namespace {

// np.mean over the non-NaN values; nullopt when there are none.
std::optional<double> mean_skip_nan(const std::vector<double>& v) {
    std::vector<double> keep;
    for (double x : v)
        if (!std::isnan(x)) keep.push_back(x);
    if (keep.empty()) return std::nullopt;
    return numpy_mean(keep.data(), keep.size());
}

bool is_integer(const std::string& s, long long* out) {
    if (s.empty()) return false;
    char* end = nullptr;
    *out = std::strtoll(s.c_str(), &end, 10);
    return *end == '\0';
}

// Labels in upstream order: integers numerically (frame_idx), everything else by name.
bool label_less(const std::string& a, const std::string& b) {
    long long x, y;
    const bool ia = is_integer(a, &x), ib = is_integer(b, &y);
    if (ia && ib) return x < y;
    if (ia != ib) return ia;
    return a < b;
}

MetricGroups group_by(const std::vector<MetricRecord>& records, const std::vector<std::string>& labels) {
    std::vector<std::string> order;
    std::map<std::string, std::vector<const ViewMetrics*>> groups;
    for (size_t i = 0; i < records.size(); ++i) {
        if (!records[i].metrics) continue;
        auto [it, fresh] = groups.try_emplace(labels[i]);
        if (fresh) order.push_back(labels[i]);
        it->second.push_back(&*records[i].metrics);
    }
    std::sort(order.begin(), order.end(), label_less);
    MetricGroups out;
    for (const std::string& k : order) out.emplace_back(k, *average_metrics(groups[k]));
    return out;
}

nlohmann::json number(double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); }

} // namespace

std::optional<MetricsAverage> average_metrics(const std::vector<const ViewMetrics*>& views) {
    if (views.empty()) return std::nullopt;
    MetricsAverage a;
    a.n_samples = int64_t(views.size());
    // Python's sum(): left to right from 0, each term m·n in double.
    double s_absrel = 0, s_d1 = 0, s_d05 = 0, s_in02 = 0;
    std::vector<double> sp, ec, rec;
    for (const ViewMetrics* v : views) {
        const double n = double(v->depth.n_pixels);
        a.n_pixels += v->depth.n_pixels;
        s_absrel += v->depth.absrel * n;
        s_d1 += v->depth.delta1 * n;
        s_d05 += v->depth.delta05 * n;
        s_in02 += v->depth.absin02 * n;
        if (v->has_gradient) {
            sp.push_back(v->gradient.spearman);
            ec.push_back(v->gradient.edge_cr);
            rec.push_back(v->gradient.rev_edge_cr);
        }
    }
    if (a.n_pixels == 0) return std::nullopt;
    const double total = double(a.n_pixels);
    a.absrel = s_absrel / total, a.delta1 = s_d1 / total, a.delta05 = s_d05 / total, a.absin02 = s_in02 / total;
    a.spearman = mean_skip_nan(sp), a.edge_cr = mean_skip_nan(ec), a.rev_edge_cr = mean_skip_nan(rec);
    return a;
}

MetricsSummary summarize_metrics(const std::vector<MetricRecord>& records) {
    MetricsSummary s;
    std::vector<const ViewMetrics*> all;
    std::vector<std::string> cams, frames;
    for (const MetricRecord& r : records) {
        if (r.metrics) all.push_back(&*r.metrics);
        cams.push_back(r.camera.empty() ? "unknown" : r.camera);
        frames.push_back(r.frame);
    }
    s.all = average_metrics(all);
    s.per_camera = group_by(records, cams);
    s.per_frame = group_by(records, frames);
    return s;
}

MetricGroups group_metrics(const std::vector<MetricRecord>& records, const std::vector<std::string>& labels) {
    if (labels.size() != records.size()) return {};
    return group_by(records, labels);
}

nlohmann::json metrics_to_json(const std::optional<ViewMetrics>& m) {
    if (!m) return nullptr;
    nlohmann::json j = {{"absrel", number(m->depth.absrel)},   {"delta1", number(m->depth.delta1)},
                        {"delta0.5", number(m->depth.delta05)}, {"absin02", number(m->depth.absin02)},
                        {"n_pixels", m->depth.n_pixels}};
    if (m->has_gradient) {
        j["spearman"] = number(m->gradient.spearman);
        j["edge_cr"] = number(m->gradient.edge_cr);
        j["rev_edge_cr"] = number(m->gradient.rev_edge_cr);
    }
    return j;
}

nlohmann::json average_to_json(const std::optional<MetricsAverage>& a) {
    nlohmann::json j = nlohmann::json::object();
    if (!a) return j;
    j["absrel"] = number(a->absrel);
    j["delta1"] = number(a->delta1);
    j["delta0.5"] = number(a->delta05);
    j["absin02"] = number(a->absin02);
    if (a->spearman) j["spearman"] = *a->spearman;
    if (a->edge_cr) j["edge_cr"] = *a->edge_cr;
    if (a->rev_edge_cr) j["rev_edge_cr"] = *a->rev_edge_cr;
    j["n_samples"] = a->n_samples;
    return j;
}

nlohmann::json groups_to_json(const MetricGroups& g) {
    nlohmann::json j = nlohmann::json::object();
    for (const auto& [k, a] : g) j[k] = average_to_json(a);
    return j;
}

} // namespace dd
