// Element types and block layouts, numbered exactly as ggml's ggml_type so GGUF files we write
// are readable by standard tools. Block layouts: see quant.h.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

namespace dd {

enum class DType : uint32_t {
    F32 = 0,
    F16 = 1,
    Q4_0 = 2,
    Q4_1 = 3,
    Q5_0 = 6,
    Q5_1 = 7,
    Q8_0 = 8,
    Q4_K = 12,
    Q5_K = 13,
    Q6_K = 14,
    I32 = 26,
    BF16 = 30,
};

struct DTypeTraits {
    const char* name;   // lower-case name, as used on command lines ("q8_0")
    int64_t block_size; // elements per block (1 for plain types)
    size_t block_bytes; // bytes per block
    bool quantized;
};

// Traits of a type; throws dd::Error for an id we do not know.
const DTypeTraits& dtype_traits(DType t);
// True if `id` is one of the DType values above.
bool dtype_is_known(uint32_t id);
// Parse a lower-case name ("f32", "q4_1", "q4_k", ...; ggml's spelling "q4_K" is accepted for
// the K-quants); returns false if unknown.
bool dtype_from_name(const std::string& name, DType* out);
const char* dtype_name(DType t);
// Bytes used by a row of `n` elements; n must be a multiple of the block size.
size_t dtype_row_bytes(DType t, int64_t n);

} // namespace dd
