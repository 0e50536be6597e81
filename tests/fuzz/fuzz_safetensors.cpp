// libFuzzer target for the safetensors reader (the converter's input: checkpoints users download):
// any input must either open or throw dd::Error. Anything else (a crash, a sanitizer report,
// another exception type, a hang) is a bug.
#include <cstddef>
#include <cstdint>

#include "tensor/error.h"
#include "tensor/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        const auto f = dd::SafetensorsFile::open_memory(data, size, "fuzz.safetensors");
        // Touch every value the reader hands out, so the sanitizers see any span that escapes
        // the input.
        for (const dd::SafetensorsTensor& t : f->tensors()) {
            if (f->find(t.name) != &t) __builtin_trap();
            if (t.data < data || t.data + t.nbytes > data + size) __builtin_trap();
            (void)t.shape_str();
            if (f->to_floats(t).size() != size_t(t.numel())) __builtin_trap();
        }
        for (const auto& kv : f->metadata()) (void)kv.second.size();
    } catch (const dd::Error&) {
    }
    return 0;
}
