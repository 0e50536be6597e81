// dd-bench: performance measurements. Subcommands:
//   ops    kernel throughput (matmul / conv / attention) at the model's shapes
//   model  the whole network on a random clip: time, GFLOP/s and memory per stage
#include <cstdio>
#include <cstring>
#include <new>
#include <string>
#include <vector>

#include "bench_model.h"
#include "bench_ops.h"
#include "tensor/error.h"

static void usage() {
    std::puts("usage: dd-bench ops [--threads N,...] [--types f32,f16,...] [--paths int8,dequant,auto] [--isa NAME]\n"
              "                    [--kernels matmul,conv,attention] [--full] [--tokens M]\n"
              "                    [--reps N] [--cpu-time]\n"
              "       dd-bench model MODEL.gguf [--frames T] [--views V] [--threads N]\n"
              "  ops   GFLOP/s of matmul, conv and attention at the model's shapes; by default M and\n"
              "        the sequence lengths are reduced so a run takes seconds; --full uses the real ones;\n"
              "        --tokens M sets the matmuls' rows (721 per view, 4326 per frame of 6 views);\n"
              "        --cpu-time times by process CPU time (steadier on a shared machine, one thread)\n"
              "  model the whole network on a random clip (default 1 frame x 6 views) with time, GFLOP/s\n"
              "        per stage, the planner's peak and the peak RSS");
}

int main(int argc, char** argv) {
    if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
        usage();
        return argc < 2 ? 2 : 0;
    }
    std::vector<std::string> args(argv + 2, argv + argc);
    try {
        if (!std::strcmp(argv[1], "ops")) return bench_ops(args);
        if (!std::strcmp(argv[1], "model")) return bench_model(args);
        std::fprintf(stderr, "dd-bench: unknown subcommand '%s'\n", argv[1]);
        usage();
        return 2;
    } catch (const dd::Error& e) {
        std::fprintf(stderr, "dd-bench: %s\n", e.what());
        return 1;
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "dd-bench: out of memory (fewer --frames or --views need less)\n");
        return 1;
    }
}
