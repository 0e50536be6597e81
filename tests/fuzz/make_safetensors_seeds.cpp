// Writes a small seed corpus for fuzz_safetensors: well-formed files with the dtypes and shapes
// the upstream checkpoints use (f32, bf16, f16, i64; 0-d, 1-d, 4-d), so the fuzzer starts inside
// the format.
#include <string>
#include <vector>

#include "fuzz/seed_writer.h"
#include "safetensors_test_util.h"

namespace {

void put(const std::string& path, const std::vector<uint8_t>& bytes) { write_seed(path, bytes.data(), bytes.size()); }

} // namespace

int main(int argc, char** argv) {
    const std::string dir = seed_dir(argc, argv);
    using ddtest::StEntry;
    const std::vector<uint8_t> two_halves = {0x00, 0x3c, 0x00, 0xc0};  // f16 1, -2; bf16 tiny values
    put(dir + "/empty.safetensors", ddtest::build_safetensors({}));
    put(dir + "/f32.safetensors",
        ddtest::build_safetensors({{"w", "F32", {2, 3}, ddtest::f32_bytes({1, 2, 3, 4, 5, 6})}}));
    put(dir + "/mixed.safetensors",
        ddtest::build_safetensors({{"blocks.0.attn.qkv.weight", "BF16", {2}, two_halves},
                                   {"blocks.0.ls1.gamma", "F16", {2, 1, 1, 1}, two_halves},
                                   {"scalar", "F32", {}, ddtest::f32_bytes({0.5f})},
                                   {"num_batches_tracked", "I64", {1}, std::vector<uint8_t>(8, 0)}}));
    return 0;
}
