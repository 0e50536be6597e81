#include "node_shapes.h"

#include <algorithm>
#include <cstdio>
#include <map>
#include <string>

#include "tensor/error.h"

namespace {

// What sets a node's cost: its op, stage, output shape and source shapes, and for the
// convolutions their kernel, stride and padding.
std::string signature(const dd::Tensor* t, const dd::Graph& g) {
    std::string s = std::string(dd::op_name(t->op)) + " | " + g.stages()[size_t(t->stage)] + " | " + t->shape_str();
    std::string from;
    for (const dd::Tensor* src : t->src)
        if (src) from += (from.empty() ? "" : " ") + src->shape_str();
    s += " | " + from;
    if (t->op == dd::Op::Conv2d)
        s += dd::strfmt(" (stride %lld, pad %lld)", (long long)t->ip[0], (long long)t->ip[2]);
    return s;
}

} // namespace

void print_slowest_shapes(const dd::Backend& backend, const dd::Graph& g, const PeakShare& pct, int top) {
    struct Sum {
        int count = 0;
        double seconds = 0, flops = 0;
    };
    std::map<std::string, Sum> by_shape;
    double total = 0;
    for (const dd::NodeTime& n : backend.node_times()) {
        Sum& s = by_shape[signature(n.node, g)];
        s.count++;
        s.seconds += n.seconds;
        s.flops += dd::node_flops(n.node);
        total += n.seconds;
    }
    if (by_shape.empty() || total <= 0) return;
    std::vector<std::pair<std::string, Sum>> rows(by_shape.begin(), by_shape.end());
    std::sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) { return a.second.seconds > b.second.seconds; });
    if (int(rows.size()) > top) rows.resize(size_t(top));
    std::printf("\nslowest node shapes (innermost dimension first; of %zu distinct):\n\n"
                "| op | stage | output | sources | count | s | %% of time | GFLOP/s | %% of peak |\n"
                "|---|---|---|---|---:|---:|---:|---:|---:|\n",
                by_shape.size());
    for (const auto& [sig, s] : rows) {
        std::printf("| %s | %d | %.4f | %.1f%% | %.1f | %s |\n", sig.c_str(), s.count, s.seconds,
                    100 * s.seconds / total, s.seconds > 0 ? s.flops * 1e-9 / s.seconds : 0.0,
                    pct(s.flops, s.seconds).c_str());
    }
}
