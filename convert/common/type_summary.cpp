#include "type_summary.h"

#include "tensor/error.h"

namespace dd {

void TypeSummary::add(DType type, TypeReason reason, int64_t params, uint64_t bytes) {
    TypeTotals& t = by_type_[type];
    t.tensors++;
    t.params += params;
    t.bytes += bytes;
    reasons_[reason]++;
}

TypeTotals TypeSummary::total() const {
    TypeTotals r;
    for (const auto& e : by_type_) {
        r.tensors += e.second.tensors;
        r.params += e.second.params;
        r.bytes += e.second.bytes;
    }
    return r;
}

std::string human_bytes(uint64_t n) {
    if (n < 1000) return strfmt("%llu B", (unsigned long long)n);
    const char* units[] = {"kB", "MB", "GB", "TB"};
    double v = double(n);
    int u = -1;
    while (v >= 1000 && u < 3) {
        v /= 1000;
        u++;
    }
    return strfmt("%.2f %s", v, units[u]);
}

void TypeSummary::print(FILE* out) const {
    std::fprintf(out, "%-6s %8s %15s %16s\n", "type", "tensors", "parameters", "bytes");
    for (const auto& e : by_type_)
        std::fprintf(out, "%-6s %8lld %15lld %16llu  (%s)\n", dtype_name(e.first), (long long)e.second.tensors,
                     (long long)e.second.params, (unsigned long long)e.second.bytes, human_bytes(e.second.bytes).c_str());
    TypeTotals t = total();
    std::fprintf(out, "%-6s %8lld %15lld %16llu  (%s)\n", "total", (long long)t.tensors, (long long)t.params,
                 (unsigned long long)t.bytes, human_bytes(t.bytes).c_str());
    std::fprintf(out, "type chosen by:");
    const char* sep = " ";
    for (const auto& r : reasons_) {
        std::fprintf(out, "%s%s %lld", sep, type_reason_name(r.first), (long long)r.second);
        sep = ", ";
    }
    std::fprintf(out, "\n");
}

} // namespace dd
