#include "options.h"

#include <cstdio>
#include <cstdlib>

#include "cli_args.h"
#include "type_rules.h"
#include "variants.h"

namespace ddqe {

const char* const kDefaultTypes = "f16,q8_0,q6_k,q5_k,q4_k,q5_0,q4_0";

void print_usage(FILE* out) {
    std::fprintf(out,
        "usage: dd-quant-eval MODEL_F32.gguf CLIP.json [--types T1,T2,...] [--recipe FILE ...]\n"
        "                     [--sensitivity] [--budget-gb X] [--recipe-out FILE]\n"
        "                     [--csv OUT.csv] [--plot OUT.png] [--threads N] [--quiet]\n"
        "\n"
        "Quantizes the model to each type (and recipe), runs the clip on it and reports bits per\n"
        "weight, file size, peak memory (weights + the run's activation peak), wall time and the\n"
        "output error against the run of MODEL itself: AbsRel and delta1 (%%) of the depth against\n"
        "the reference depth (non-sky pixels), max and mean |dS_pix|, and the change of EdgeCR.\n"
        "\n"
        "  --types LIST      output types (%s; default %s)\n"
        "  --recipe FILE     lines 'PATTERN TYPE': tensors whose GGUF name matches the glob get TYPE\n"
        "                    (the last matching line wins; unmatched tensors stay f32). The converter's\n"
        "                    rules still apply: norms, biases, embeddings and tiny tensors stay f32,\n"
        "                    rows that do not fit the type's blocks fall back. Repeatable.\n"
        "  --sensitivity     quantize each tensor group (per block attention / MLP, heads, adapter,\n"
        "                    camera encoder, metric branch) alone to the lowest type of --types and\n"
        "                    rank the groups by the error they add\n"
        "  --budget-gb X     with --sensitivity: propose (and evaluate) a mix of the lowest and the\n"
        "                    highest type of --types (f16 if they are the same) that fits X GB\n"
        "  --recipe-out FILE write the proposed recipe there\n"
        "  --csv FILE        the results as CSV     --plot FILE   AbsRel against bits per weight (PNG)\n"
        "  --threads N       CPU threads (default: all cores)\n"
        "\n"
        "Each variant is written to a temporary GGUF under $TMPDIR (or /tmp) and removed after its run.\n",
        dd::output_type_list().c_str(), kDefaultTypes);
}

Options parse_options(int argc, char** argv) {
    Options o;
    std::string types = kDefaultTypes;
    std::vector<std::string> pos;
    dd::cli::Args args("dd-quant-eval", argc, argv, "\n(run dd-quant-eval --help for usage)");
    while (args.next()) {
        const std::string& a = args.arg();
        if (a == "-h" || a == "--help") {
            print_usage(stdout);
            std::exit(0);
        } else if (a == "--types") types = args.value();
        else if (a == "--recipe") o.recipes.push_back(args.value());
        else if (a == "--sensitivity") o.sensitivity = true;
        else if (a == "--budget-gb") {
            const std::string v = args.value();
            if (!dd::cli::parse_double(v, &o.budget_gb) || !(o.budget_gb > 0))
                args.fail("--budget-gb: expected a size in GB > 0, got '" + v + "'");
        } else if (a == "--recipe-out") o.recipe_out = args.value();
        else if (a == "--csv") o.csv = args.value();
        else if (a == "--plot") o.plot = args.value();
        else if (a == "--threads") o.threads = int(args.integer(0, 4096));
        else if (a == "--quiet" || a == "-q") o.quiet = true;
        else if (args.is_option()) args.fail("unknown option '" + a + "'");
        else pos.push_back(a);
    }
    if (pos.size() != 2) args.fail("expected MODEL_F32.gguf CLIP.json");
    o.model = pos[0];
    o.clip = pos[1];
    try {
        o.types = parse_type_list(types);
    } catch (const std::exception& e) {
        args.fail(e.what());
    }
    if (o.budget_gb > 0 && !o.sensitivity) args.fail("--budget-gb needs --sensitivity");
    if (!o.recipe_out.empty() && o.budget_gb <= 0) args.fail("--recipe-out needs --sensitivity and --budget-gb");
    return o;
}

} // namespace ddqe
