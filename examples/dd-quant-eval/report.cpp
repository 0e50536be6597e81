#include "report.h"

#include <cmath>

#include "pipeline/atomic_file.h"
#include "tensor/error.h"
#include "type_summary.h"

namespace ddqe {

const char* const kCsvHeader =
    "kind,variant,bpw,bpw_quantized,params,quantized_params,file_bytes,weight_bytes,activation_peak_bytes,"
    "peak_bytes,seconds,absrel,delta1,max_abs_dspix,mean_abs_dspix,edge_cr,delta_edge_cr,sky_changed_pct,scale_change_pct,absrel_same_scale";

namespace {

std::string num(double v, const char* fmt = "%.4g") {
    if (std::isnan(v)) return "nan";
    return dd::strfmt(fmt, v);
}

void print_row(FILE* out, const char* kind, const EvalRow& r) {
    const bool q = r.size.quantized_params > 0;
    std::fprintf(out, "%-28s %-8s %7.3f %7s %10s %10s %8.2f", r.variant.label.c_str(), kind, r.size.bpw(),
                 q ? num(r.size.bpw_quantized(), "%.3f").c_str() : "-", dd::human_bytes(r.file_bytes).c_str(),
                 dd::human_bytes(r.peak_bytes()).c_str(), r.seconds);
    if (r.has_error) {
        const OutputError& e = r.error;
        std::fprintf(out, " %10s %8s %10s %10s %8s %9s %8s %8s %10s\n", num(e.absrel).c_str(),
                     num(e.delta1, "%.3f").c_str(), num(e.max_dspix).c_str(), num(e.mean_dspix).c_str(),
                     num(e.edge_cr, "%.4f").c_str(), num(e.delta_edge_cr, "%+.4f").c_str(),
                     num(e.sky_changed, "%.3f").c_str(), num(e.scale_change, "%+.3f").c_str(),
                     num(e.absrel_same_scale).c_str());
    } else {
        std::fprintf(out, " %10s %8s %10s %10s %8s %9s %8s %8s %10s\n", "-", "-", "-", "-", "-", "-", "-", "-", "-");
    }
}

std::string csv_row(const char* kind, const EvalRow& r) {
    auto g = [](double v) { return std::isnan(v) ? std::string("nan") : dd::strfmt("%.9g", v); };
    std::string s = dd::strfmt("%s,%s,%s,%s,%lld,%lld,%llu,%llu,%llu,%llu,%s", kind, r.variant.label.c_str(),
                               g(r.size.bpw()).c_str(),
                               r.size.quantized_params ? g(r.size.bpw_quantized()).c_str() : "",
                               (long long)r.size.params, (long long)r.size.quantized_params,
                               (unsigned long long)r.file_bytes, (unsigned long long)r.size.bytes,
                               (unsigned long long)r.activation_peak, (unsigned long long)r.peak_bytes(),
                               g(r.seconds).c_str());
    if (r.has_error) {
        const OutputError& e = r.error;
        for (double v : {e.absrel, e.delta1, e.max_dspix, e.mean_dspix, e.edge_cr, e.delta_edge_cr, e.sky_changed,
                         e.scale_change, e.absrel_same_scale})
            s += "," + g(v);
    } else {
        s += ",,,,,,,,,";
    }
    return s + "\n";
}

} // namespace

void print_table(FILE* out, const EvalRow& reference, const std::vector<EvalRow>& rows) {
    std::fprintf(out, "%-28s %-8s %7s %7s %10s %10s %8s %10s %8s %10s %10s %8s %9s %8s %8s %10s\n", "variant",
                 "kind", "bpw", "bpw(q)", "file", "peak mem", "time s", "AbsRel", "delta1%", "max|dS|", "mean|dS|",
                 "EdgeCR", "dEdgeCR", "sky chg%", "d s_g %", "AbsRel@s");
    print_row(out, "ref", reference);
    for (const EvalRow& r : rows) print_row(out, variant_kind_name(r.variant.kind), r);
}

void write_csv(const std::string& path, const EvalRow& reference, const std::vector<EvalRow>& rows) {
    std::string text = std::string(kCsvHeader) + "\n" + csv_row("reference", reference);
    for (const EvalRow& r : rows) text += csv_row(variant_kind_name(r.variant.kind), r);
    dd::write_file_atomic(path, text.data(), text.size());
}

void print_ranking(FILE* out, const std::vector<EvalRow>& groups, const std::string& low_type) {
    std::fprintf(out, "\nsensitivity: one group at a time in %s, the rest f32 (most harmful first)\n", low_type.c_str());
    std::fprintf(out, "%4s  %-28s %12s %10s %10s %8s %10s %9s %8s %8s %10s\n", "rank", "group", "params(q)", "size",
                 "AbsRel", "delta1%", "max|dS|", "dEdgeCR", "sky chg%", "d s_g %", "AbsRel@s");
    int rank = 1;
    for (const EvalRow& r : groups) {
        const OutputError& e = r.error;
        std::fprintf(out, "%4d  %-28s %12lld %10s %10s %8s %10s %9s %8s %8s %10s\n", rank++, r.variant.label.c_str(),
                     (long long)r.size.quantized_params, dd::human_bytes(r.file_bytes).c_str(), num(e.absrel).c_str(),
                     num(e.delta1, "%.3f").c_str(), num(e.max_dspix).c_str(), num(e.delta_edge_cr, "%+.4f").c_str(),
                     num(e.sky_changed, "%.3f").c_str(), num(e.scale_change, "%+.3f").c_str(),
                     num(e.absrel_same_scale).c_str());
    }
}

} // namespace ddqe
