// dd-bench: performance measurements. Subcommands:
//   ops    kernel throughput (matmul / conv / attention) at the model's shapes
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "bench_ops.h"
#include "tensor/error.h"

static void usage() {
    std::puts("usage: dd-bench ops [--threads N,...] [--types f32,f16,...] [--isa NAME] [--full] [--reps N]\n"
              "  ops   GFLOP/s of matmul, conv and attention at the model's shapes; by default M and\n"
              "        the sequence lengths are reduced so a run takes seconds; --full uses the real ones");
}

int main(int argc, char** argv) {
    if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
        usage();
        return argc < 2 ? 2 : 0;
    }
    std::vector<std::string> args(argv + 2, argv + argc);
    try {
        if (!std::strcmp(argv[1], "ops")) return bench_ops(args);
        std::fprintf(stderr, "dd-bench: unknown subcommand '%s'\n", argv[1]);
        usage();
        return 2;
    } catch (const dd::Error& e) {
        std::fprintf(stderr, "dd-bench: %s\n", e.what());
        return 1;
    }
}
