// Writes a small seed corpus for fuzz_gguf: valid files covering every value type, every dtype,
// nested arrays and a non-default alignment, so the fuzzer starts from deep inside the format.
#include <cstdio>
#include <string>
#include <vector>

#include "fuzz/seed_writer.h"
#include "tensor/error.h"
#include "tensor/gguf.h"

using namespace dd;

int main(int argc, char** argv) {
    const std::string dir = seed_dir(argc, argv);
    try {
        GgufWriter{}.write(dir + "/empty.gguf");

        GgufWriter kv;
        kv.set_u8("u8", 1); kv.set_i8("i8", -1); kv.set_u16("u16", 2); kv.set_i16("i16", -2);
        kv.set_u32("u32", 3); kv.set_i32("i32", -3); kv.set_u64("u64", 4); kv.set_i64("i64", -4);
        kv.set_f32("f32", 0.5f); kv.set_f64("f64", 0.25); kv.set_bool("b", true); kv.set_str("s", "text");
        kv.set_arr_u8("au8", {1, 2}); kv.set_arr_i16("ai16", {-1}); kv.set_arr_u32("au32", {7});
        kv.set_arr_i64("ai64", {-9}); kv.set_arr_f32("af32", {1.5f}); kv.set_arr_f64("af64", {2.5});
        kv.set_arr_bool("ab", {true, false}); kv.set_arr_str("as", {"a", "bc"});
        kv.set_arr_arr_str("aas", {{"x"}, {"y", "z"}});
        kv.write(dir + "/kv.gguf");

        const DType types[] = {DType::F32, DType::F16, DType::BF16, DType::Q4_0, DType::Q4_1,
                               DType::Q5_0, DType::Q5_1, DType::Q8_0, DType::I32};
        std::vector<uint8_t> bytes(4096, 0x5a);
        GgufWriter t;
        t.set_str("general.architecture", "drivingdepth");
        for (DType ty : types) {
            const int64_t ne[2] = {32, 2};
            t.add_tensor(std::string("w.") + dtype_name(ty), ty, 2, ne, bytes.data());
        }
        t.write(dir + "/tensors.gguf");

        GgufWriter a;
        a.set_alignment(64);
        const int64_t ne4[4] = {2, 3, 1, 2};
        a.add_tensor("a", DType::F32, 4, ne4, bytes.data());
        a.add_tensor("b", DType::F16, 1, ne4, bytes.data());
        a.write(dir + "/align64.gguf");
    } catch (const Error& e) {
        std::fprintf(stderr, "make_gguf_seeds: %s\n", e.what());
        return 1;
    }
    return 0;
}
