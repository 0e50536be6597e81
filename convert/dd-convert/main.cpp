// dd-convert: upstream DrivingDepth / DA3-nested checkpoints (safetensors) -> one GGUF file.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "cli_args.h"
#include "convert.h"
#include "presets.h"
#include "tensor/error.h"

namespace {

void usage(FILE* out) {
    std::fprintf(out,
        "usage: dd-convert MODEL.safetensors [--config CONFIG.json | --preset NAME]\n"
        "                  [--merge OTHER.safetensors ...] --out OUT.gguf [--type TYPE] [--keep PATTERN=TYPE ...]\n"
        "       dd-convert --random (--preset NAME | --config CONFIG.json) --out OUT.gguf [--type TYPE] [--seed N]\n"
        "\n"
        "Converts an upstream checkpoint (keys with or without the 'model.' prefix) into the single GGUF\n"
        "file the runtime loads. Hyper-parameters come from --config (an upstream config.json; default:\n"
        "config.json next to MODEL) or --preset, and are checked against every tensor shape.\n"
        "\n"
        "  --config FILE      upstream config.json (effective_constructor_args, or a preset model_name)\n"
        "  --preset NAME      built-in hyper-parameters: %s\n"
        "  --merge FILE       another safetensors file; on shared keys the file listed last wins\n"
        "                     (e.g. the official DA3 file, then --merge the DrivingDepth weights)\n"
        "  --out FILE         output GGUF (written as FILE.tmp, renamed when complete)\n"
        "  --type TYPE        %s (default f32). Norms, biases, embeddings, 1-D and\n"
        "                     tiny tensors stay f32; K-quant rows not a multiple of 256 get q5_0 (q4_k),\n"
        "                     q5_1 (q5_k) or q8_0 (q6_k); rows that do not fill whole blocks (conv kernels) get f16\n"
        "  --keep PAT=TYPE    type for tensors whose GGUF name matches the glob PAT (repeatable; last wins)\n"
        "  --allow-unexpected skip checkpoint tensors the model does not have (listed) instead of failing\n"
        "  --random           write random values of every real shape (benchmarks without weights)\n"
        "  --seed N           seed for --random (default %llu)\n"
        "  --dry-run          check everything and print the per-type summary; write nothing\n"
        "  --quiet            no progress or notes on stderr\n"
        "  --help             this text\n"
        "\n"
        "PyTorch .pth files are not read (unpickling can run code); dd-convert prints the one-line Python\n"
        "command that re-saves one as safetensors. Tensor names and metadata keys: gguf-weights/README.md.\n",
        [] {
            std::string s;
            for (const std::string& p : dd::preset_names()) s += (s.empty() ? "" : ", ") + p;
            return s;
        }().c_str(),
        dd::output_type_list().c_str(), (unsigned long long)dd::kDefaultRandomSeed);
}

std::string skipped(const dd::ConvertReport& r) {
    std::string s;
    if (r.skipped_official) s += dd::strfmt("%zu official-only", r.skipped_official);
    if (r.skipped_unexpected) s += dd::strfmt("%s%zu unexpected", s.empty() ? "" : ", ", r.skipped_unexpected);
    return s.empty() ? s : " (" + s + " skipped)";
}

} // namespace

int main(int argc, char** argv) {
    dd::ConvertOptions o;
    bool quiet = false;
    dd::cli::Args args("dd-convert", argc, argv, "\n(run dd-convert --help for usage)");
    try {
        while (args.next()) {
            const std::string& a = args.arg();
            if (a == "-h" || a == "--help") {
                usage(stdout);
                return 0;
            } else if (a == "--config") {
                o.config = args.value();
            } else if (a == "--preset") {
                o.preset = args.value();
            } else if (a == "--merge") {
                o.merges.push_back(args.value());
            } else if (a == "--out" || a == "-o") {
                o.out = args.value();
            } else if (a == "--type") {
                o.type = args.parsed([](const std::string& v) { return dd::parse_output_type(v, "--type"); });
            } else if (a == "--keep") {
                o.keeps.push_back(args.parsed(dd::parse_keep_rule));
            } else if (a == "--random") {
                o.random = true;
            } else if (a == "--seed") {
                o.seed = args.unsigned64();
            } else if (a == "--allow-unexpected") {
                o.allow_unexpected = true;
            } else if (a == "--dry-run") {
                o.dry_run = true;
            } else if (a == "--quiet" || a == "-q") {
                quiet = true;
            } else if (args.is_option()) {
                args.fail("unknown option '" + a + "'");
            } else if (o.input.empty()) {
                o.input = a;
            } else {
                args.fail("more than one input file ('" + o.input + "', '" + a + "'); use --merge for more");
            }
        }
        if (o.random && (!o.input.empty() || !o.merges.empty())) args.fail("--random takes no input checkpoint");
        if (!o.random && o.input.empty()) args.fail("no input checkpoint");
        if (o.out.empty() && !o.dry_run) args.fail("no output: pass --out OUT.gguf");
        if (quiet) o.log = nullptr;

        const auto t0 = std::chrono::steady_clock::now();
        dd::ConvertReport r = dd::convert_model(o);
        const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (!quiet) {
            std::printf("%s %s: '%s', %zu tensors%s in %.1f s\n", o.dry_run ? "checked (dry run, nothing written)" : "wrote",
                        o.dry_run ? (o.random ? "--random" : o.input.c_str()) : o.out.c_str(), r.name.c_str(), r.tensors,
                        skipped(r).c_str(),
                        secs);
            std::printf("model: %s\n", r.hp.has_drivingdepth() ? "DrivingDepth (adapter + pixel-scale head)"
                                                              : "DA3 nested (no adapter: S_pix = 1)");
            r.summary.print(stdout);
        }
        return 0;
    } catch (const dd::Error& e) {
        std::fprintf(stderr, "dd-convert: error: %s\n", e.what());
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "dd-convert: error: %s\n", e.what());
        return 1;
    }
}
