// dd-quantize: re-type an F32/F16/BF16 drivingdepth GGUF without the source checkpoint.
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "cli_args.h"
#include "requantize.h"
#include "tensor/error.h"

namespace {

void usage(FILE* out) {
    std::fprintf(out,
        "usage: dd-quantize IN.gguf OUT.gguf TYPE [--keep PATTERN=TYPE ...] [--quiet]\n"
        "\n"
        "Writes the model in IN.gguf with tensors of TYPE (%s), by the same rules as\n"
        "dd-convert --type: norms, biases, embeddings, 1-D and tiny tensors stay f32; K-quant rows that are\n"
        "not a multiple of 256 get q5_0 (q4_k), q5_1 (q5_k) or q8_0 (q6_k); rows that do not fill whole\n"
        "blocks (conv kernels) get f16; --keep PAT=TYPE sets the type of tensors whose GGUF name\n"
        "matches the glob PAT (repeatable; last wins). IN must hold F32/F16/BF16 tensors (no double\n"
        "quantization). OUT is written as OUT.tmp and renamed when complete.\n",
        dd::output_type_list().c_str());
}

} // namespace

int main(int argc, char** argv) {
    dd::RequantizeOptions o;
    std::vector<std::string> pos;
    bool quiet = false;
    dd::cli::Args args("dd-quantize", argc, argv, "\n(run dd-quantize --help for usage)");
    try {
        while (args.next()) {
            const std::string& a = args.arg();
            if (a == "-h" || a == "--help") {
                usage(stdout);
                return 0;
            } else if (a == "--keep") {
                o.keeps.push_back(args.parsed(dd::parse_keep_rule));
            } else if (a == "--quiet" || a == "-q") {
                quiet = true;
            } else if (args.is_option()) {
                args.fail("unknown option '" + a + "'");
            } else {
                pos.push_back(a);
            }
        }
        if (pos.size() != 3) args.fail("expected IN.gguf OUT.gguf TYPE");
        o.in = pos[0];
        o.out = pos[1];
        try {
            o.type = dd::parse_output_type(pos[2], "TYPE");
        } catch (const dd::Error& e) {
            args.fail(e.what());
        }
        if (quiet) o.log = nullptr;
        const auto t0 = std::chrono::steady_clock::now();
        dd::TypeSummary s = dd::requantize_model(o);
        const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (!quiet) {
            std::printf("wrote %s (%s) in %.1f s\n", o.out.c_str(), pos[2].c_str(), secs);
            s.print(stdout);
        }
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "dd-quantize: error: %s\n", e.what());
        return 1;
    }
}
