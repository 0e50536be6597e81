// libFuzzer target for the GGUF reader: any input must either open or throw dd::Error. Anything
// else (a crash, a sanitizer report, another exception type, a hang) is a bug.
#include <cstddef>
#include <cstdint>

#include "tensor/error.h"
#include "tensor/gguf.h"

namespace {

// Calls a getter, accepting the dd::Error a type mismatch or out-of-range value raises.
template <class F> void try_get(F&& f) {
    try {
        f();
    } catch (const dd::Error&) {
    }
}

// Touches everything the reader hands out, so the sanitizers see any span that escapes the input.
void exercise(const dd::GgufFile& f) {
    for (const dd::GgufKv& kv : f.kvs()) {
        (void)f.value_to_string(kv, 4);
        if (f.find_kv(kv.key) == nullptr) __builtin_trap();
        const std::string& k = kv.key;
        try_get([&] { (void)f.get_i64(k); });
        try_get([&] { (void)f.get_u64(k); });
        try_get([&] { (void)f.get_u8(k); });
        try_get([&] { (void)f.get_f64(k); });
        try_get([&] { (void)f.get_bool(k); });
        try_get([&] { (void)f.get_str(k); });
        try_get([&] { (void)f.get_arr_i32(k); });
        try_get([&] { (void)f.get_arr_f32(k); });
        try_get([&] { (void)f.get_arr_bool(k); });
        try_get([&] { (void)f.get_arr_str(k); });
        try_get([&] { (void)f.get_arr_arr_str(k); });
    }
    volatile uint8_t sink = 0;
    for (const dd::GgufTensor& t : f.tensors()) {
        const uint8_t* p = static_cast<const uint8_t*>(t.data);
        sink = sink + p[0] + p[t.nbytes - 1];
        if (f.find_tensor(t.name) != &t) __builtin_trap();
    }
    (void)sink;
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        auto f = dd::GgufFile::open_memory(data, size, "fuzz.gguf");
        exercise(*f);
    } catch (const dd::Error&) {
    }
    return 0;
}
