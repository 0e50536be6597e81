// Aggregation of per-view metrics as upstream's merge_inference_jsons: over all views that have
// metrics, depth metrics pixel-weighted (Σ m·n_pixels / Σ n_pixels, summed in record order),
// Spearman / EdgeCR / RevEdgeCR plain means over views with NaNs skipped (numpy mean); also per
// camera and per frame. JSON in upstream's key names.
#pragma once
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "pipeline/metrics.h"

namespace dd {

struct MetricsAverage {
    int64_t n_samples = 0;  // views with metrics
    int64_t n_pixels = 0;   // Σ n_pixels (not in upstream's JSON; handy for tables)
    double absrel = 0, delta1 = 0, delta05 = 0, absin02 = 0;
    // Absent when no view has a non-NaN value (upstream then omits the key).
    std::optional<double> spearman, edge_cr, rev_edge_cr;
};

// nullopt for no views with metrics (upstream: {}).
std::optional<MetricsAverage> average_metrics(const std::vector<const ViewMetrics*>& views);

struct MetricRecord {
    std::string camera;                  // upstream: parent folder of rel_path ("unknown" if none)
    std::string frame;                   // upstream: frame_idx
    std::optional<ViewMetrics> metrics;  // nullopt: no valid pixel, left out of every average
};

using MetricGroups = std::vector<std::pair<std::string, MetricsAverage>>;

struct MetricsSummary {
    std::optional<MetricsAverage> all;
    MetricGroups per_camera;  // sorted by name
    MetricGroups per_frame;   // sorted numerically when the labels are integers, else by name
};

MetricsSummary summarize_metrics(const std::vector<MetricRecord>& records);

// Groups views by an arbitrary label (e.g. clip) with the same rules.
MetricGroups group_metrics(const std::vector<MetricRecord>& records, const std::vector<std::string>& labels);

// {"absrel", "delta1", "delta0.5", "absin02", "n_pixels"[, "spearman", "edge_cr", "rev_edge_cr"]};
// NaN becomes null. null for no metrics.
nlohmann::json metrics_to_json(const std::optional<ViewMetrics>& m);
// Upstream's weighted_avg dict (+ "n_samples"); {} when empty.
nlohmann::json average_to_json(const std::optional<MetricsAverage>& a);
nlohmann::json groups_to_json(const MetricGroups& g);

} // namespace dd
