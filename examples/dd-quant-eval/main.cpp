// dd-quant-eval: how much output quality each quantization costs, measured on a real clip.
// Quantizes MODEL (F32) per type / recipe / tensor group, runs CLIP on every variant and
// compares the outputs with the run of MODEL itself. See docs/quantization.md.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "evaluate.h"
#include "model/hparams.h"
#include "options.h"
#include "pipeline/atomic_file.h"
#include "pipeline/clip_json.h"
#include "pipeline/preprocess.h"
#include "plot.h"
#include "report.h"
#include "sensitivity.h"
#include "tensor/error.h"
#include "tensor/gguf.h"
#include "type_summary.h"

using namespace ddqe;

namespace {

struct Session {
    Options opt;
    EvalContext ctx;
    Reference ref;
    EvalRow ref_row;
    std::unique_ptr<dd::GgufFile> model;
    int done = 0, total = 0;

    EvalRow run(const Variant& v) {
        if (!opt.quiet) std::fprintf(stderr, "dd-quant-eval: [%d/%d] %s ...", ++done, total, v.label.c_str());
        std::fflush(stderr);
        EvalRow r = evaluate(v, ctx, ref);
        if (!opt.quiet) std::fprintf(stderr, " %.1f s, AbsRel %.4g\n", r.seconds, r.error.absrel);
        return r;
    }
};

std::string base_name(const std::string& path) {
    const size_t slash = path.find_last_of('/');
    return slash == std::string::npos ? path : path.substr(slash + 1);
}

dd::DType lowest_type(const std::vector<dd::DType>& types) {
    const dd::DType* low = nullptr;
    for (const dd::DType& t : types)
        if (t != dd::DType::F32 && (!low || type_bits(t) < type_bits(*low))) low = &t;
    if (!low) dd::fail("--sensitivity needs a type below f32 in --types (e.g. --types q8_0,q4_k)");
    return *low;
}

dd::DType highest_type(const std::vector<dd::DType>& types, dd::DType low) {
    dd::DType high = low;
    for (dd::DType t : types)
        if (t != dd::DType::F32 && type_bits(t) > type_bits(high)) high = t;
    return high == low ? dd::DType::F16 : high;
}

struct SensitivityResult {
    std::vector<EvalRow> ranked;  // most harmful first
    std::string proposal;         // the report on the proposed recipe (printed after the tables)
};

// Runs --sensitivity; with --budget-gb the proposed mix is evaluated and appended to rows.
SensitivityResult sensitivity(Session& s, std::vector<EvalRow>* rows) {
    const dd::DType low = lowest_type(s.opt.types), high = highest_type(s.opt.types, low);
    const std::vector<TensorGroup> groups = tensor_groups(*s.model, low);
    if (groups.empty()) dd::fail("%s: no tensor group changes at %s", s.opt.model.c_str(), dd::dtype_name(low));
    s.total += int(groups.size()) + (s.opt.budget_gb > 0 ? 1 : 0);
    SensitivityResult res;
    for (const TensorGroup& g : groups) {
        Variant v;
        v.kind = VariantKind::Group;
        v.label = g.name;
        v.rules = {{g.pattern, low}};
        res.ranked.push_back(s.run(v));
    }
    std::stable_sort(res.ranked.begin(), res.ranked.end(), [](const EvalRow& a, const EvalRow& b) {
        const double x = std::isnan(a.error.absrel) ? -1 : a.error.absrel, y = std::isnan(b.error.absrel) ? -1 : b.error.absrel;
        return x > y;
    });
    if (s.opt.budget_gb <= 0) return res;

    const uint64_t budget = uint64_t(s.opt.budget_gb * 1e9);
    const Proposal p = propose_recipe(*s.model, res.ranked, low, high, budget);
    if (!p.fits) {
        res.proposal = dd::strfmt("\nno proposal: even every group at %s needs %s, over the budget of %s\n",
                                  dd::dtype_name(low), dd::human_bytes(p.file_bytes).c_str(),
                                  dd::human_bytes(budget).c_str());
        --s.total;
        return res;
    }
    Variant v;
    v.kind = VariantKind::Proposed;
    v.label = "proposed";
    v.rules = p.rules;
    rows->push_back(s.run(v));
    const std::string text = recipe_text(p.rules);
    res.proposal = dd::strfmt("\nproposed recipe for a budget of %s (%llu bytes): everything at %s, %zu group(s) "
                              "raised to %s; the file has %llu bytes (row 'proposed' above):\n",
                              dd::human_bytes(budget).c_str(), (unsigned long long)budget, dd::dtype_name(low),
                              p.raised.size(), dd::dtype_name(high), (unsigned long long)rows->back().file_bytes) +
                   text;
    if (!s.opt.recipe_out.empty()) dd::write_file_atomic(s.opt.recipe_out, text.data(), text.size());
    return res;
}

void write_plot(const Session& s, const std::vector<EvalRow>& rows) {
    PlotSpec spec{"DEPTH ERROR VS SIZE: " + base_name(s.opt.model), "bits per weight", "AbsRel vs reference", {},
                  "AbsRel", "AbsRel at the reference's s_g"};
    bool has_f32 = false;
    for (const EvalRow& r : rows) has_f32 |= r.variant.kind == VariantKind::Type && r.variant.type == dd::DType::F32;
    if (!has_f32) spec.points.push_back({s.ref_row.size.bpw(), 0.0, "reference", 0.0});
    for (const EvalRow& r : rows)
        spec.points.push_back({r.size.bpw(), r.error.absrel, r.variant.label, r.error.absrel_same_scale});
    write_plot_png(s.opt.plot, spec);
}

int run(Session& s) {
    s.model = dd::GgufFile::open(s.opt.model);
    const dd::HParams hp = dd::read_hparams(*s.model);
    const dd::RawClip raw = dd::load_clip_json(s.opt.clip);
    const dd::ClipData clip = dd::preprocess_clip(raw, hp.pre.image_w, hp.pre.image_h, hp.pre.mean, hp.pre.std,
                                                  hp.pre.min_depth, hp.pre.max_depth);
    s.ctx.model_path = s.opt.model;
    s.ctx.hp = &hp;
    s.ctx.clip = &clip;
    s.ctx.run.threads = s.opt.threads;

    // Everything that can be wrong with the request is found before the first (long) run.
    std::vector<Variant> variants;
    for (dd::DType t : s.opt.types) variants.push_back(type_variant(t));
    for (const std::string& path : s.opt.recipes) {
        Variant v;
        v.kind = VariantKind::Recipe;
        v.label = "recipe:" + base_name(path);
        v.rules = load_recipe(path);
        variants.push_back(v);
    }
    if (s.opt.sensitivity) lowest_type(s.opt.types);

    s.total = 1 + int(variants.size());
    if (!s.opt.quiet) std::fprintf(stderr, "dd-quant-eval: [1/%d] reference (%s) ...", s.total, base_name(s.opt.model).c_str());
    s.ref_row.variant.label = "reference";
    s.ref_row.size = stored_size(*s.model);
    s.ref = make_reference(timed_run(*s.model, s.ctx, &s.ref_row), clip);
    s.done = 1;
    if (!s.opt.quiet) std::fprintf(stderr, " %.1f s\n", s.ref_row.seconds);

    std::vector<EvalRow> rows;
    for (const Variant& v : variants) rows.push_back(s.run(v));
    SensitivityResult sens;
    if (s.opt.sensitivity) sens = sensitivity(s, &rows);
    const std::vector<EvalRow>& groups = sens.ranked;

    std::printf("\n%s on %s: %d frame(s) x %d view(s) at %dx%d, mode %s\n", base_name(s.opt.model).c_str(),
                base_name(s.opt.clip).c_str(), clip.T, clip.V, clip.W, clip.H, dd::run_mode_name(s.ref.run.mode));
    print_table(stdout, s.ref_row, rows);
    if (!groups.empty()) print_ranking(stdout, groups, dd::dtype_name(lowest_type(s.opt.types)));
    std::fputs(sens.proposal.c_str(), stdout);
    std::vector<EvalRow> all = rows;
    all.insert(all.end(), groups.begin(), groups.end());
    if (!s.opt.csv.empty()) write_csv(s.opt.csv, s.ref_row, all);
    if (!s.opt.plot.empty()) write_plot(s, rows);
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    Session s;
    s.opt = parse_options(argc, argv);
    try {
        return run(s);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "\ndd-quant-eval: error: %s\n", e.what());
        return 1;
    }
}
